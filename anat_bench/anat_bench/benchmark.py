"""``anat_benchmark`` (``make bench``): what one tick costs, and what the loop holds.

Writes ``results.json`` and ``results.md`` to ``--out`` (default ``bench/``), from one run:

1. cores: the per-tick cost of the control-loop cores for the 5-joint and the 7-joint
   model, and of the hierarchical law on generated chains of 10, 20 and 30 joints, in
   microseconds and as ratios to one Pinocchio call (``rnea``, ``aba``) in the same run;
2. pingpong: the bare middleware's limit, a 1 kHz JointState ping-pong in one process
   and across two, on both executors;
3. loop: the closed loop in real time at 1 kHz per layout, as the plant saw it
   (periods answered on time, command latency), with the CPU of each process;
4. rates: the highest rate each layout holds with under 1 % of its periods missed;
5. lockstep: simulated seconds per wall-clock second, per layout;
6. serial: the link alone, a host streaming COMMANDs against ``anat_mcu_emulator`` on a
   pty at 115200 baud and 1 Mbaud: STATE frames per second against the wire limit
   computed from the frame sizes, and the command-to-state round trip.

Timings vary run to run on a shared machine: every figure is the median of repeats
with its spread; the cores are timed interleaved, and a ratio is the median over the
repeats of the ratio within each repeat. Not a test: no
threshold here fails anything; the floors are reported as met or not.
"""


from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from anat_bench.cores import run_cores
from anat_bench.graph_runs import Domains, run_lockstep, run_loop, run_pingpong, run_rates
from anat_bench.link_runs import run_firmware, run_serial
from anat_bench.results import machine, markdown
from anat_bringup.graph import LAYOUTS

SECTIONS = ('cores', 'pingpong', 'loop', 'rates', 'lockstep', 'serial', 'firmware')


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``anat_benchmark``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0].strip('`'))
    parser.add_argument('--out', type=Path, default=Path('bench'),
                        help='folder for results.json and results.md (default bench/)')
    parser.add_argument('--quick', action='store_true',
                        help='fewer calls and shorter runs: a smoke test, not figures')
    parser.add_argument('--sections', default=','.join(SECTIONS),
                        help=f'comma-separated subset of {",".join(SECTIONS)}')
    parser.add_argument('--layouts', default=','.join(LAYOUTS),
                        help='comma-separated subset of the process layouts the graph runs '
                        f'take ({",".join(LAYOUTS)})')
    args = parser.parse_args(argv)
    sections = [s for s in args.sections.split(',') if s]
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        parser.error(f'unknown sections {sorted(unknown)}; choose from {list(SECTIONS)}')
    layouts = [layout for layout in LAYOUTS if layout in args.layouts.split(',')]
    unknown = set(args.layouts.split(',')) - set(LAYOUTS)
    if unknown or not layouts:
        parser.error(f'layouts {args.layouts!r}: choose from {list(LAYOUTS)}')
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {'machine': machine(), 'quick': args.quick, 'layouts': layouts}
    domains = Domains()
    with tempfile.TemporaryDirectory(prefix='anat_bench_') as tmp:
        folder = Path(tmp)
        steps: dict[str, Callable[[], Any]] = {
            'cores': lambda: run_cores(args.quick),
            'pingpong': lambda: run_pingpong(args.quick, domains, layouts),
            'loop': lambda: run_loop(args.quick, folder, domains, layouts),
            'rates': lambda: run_rates(args.quick, folder, domains, layouts, results.get('loop')),
            'lockstep': lambda: run_lockstep(args.quick, folder, domains, layouts),
            'serial': lambda: run_serial(args.quick, folder, domains),
            'firmware': lambda: run_firmware(args.quick, folder),
        }
        for name in SECTIONS:
            if name in sections:
                start = time.monotonic()
                print(f'anat_benchmark: {name} ...', file=sys.stderr, flush=True)
                results[name] = steps[name]()
                print(f'anat_benchmark: {name} done in {time.monotonic() - start:.0f} s',
                      file=sys.stderr, flush=True)
    (args.out / 'results.json').write_text(json.dumps(results, indent=2) + '\n',
                                           encoding='utf-8')
    text = markdown(results)
    (args.out / 'results.md').write_text(text, encoding='utf-8')
    print(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
