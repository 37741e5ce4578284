"""``anat_benchmark --quick``: every section runs, measures and writes both result files."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from typing import Any

from anat_ros_util.processes import leftover_processes

#: The small configuration of the smoke test: the quick variant, the default layout.
SMOKE = ('--quick', '--layouts', 'composed')


def measured(figures: dict[str, Any], *keys: str) -> bool:
    """Whether ``figures`` holds each of ``keys`` as a finite number (no error instead)."""
    return 'error' not in figures and all(
        isinstance(figures.get(k), int | float) and math.isfinite(figures[k]) for k in keys)


def test_quick_benchmark_measures_every_section(tmp_path):
    """Every section (cores .. firmware) on the smoke configuration: each figure measured.

    A smoke test of the machinery, not a measurement: every figure is there, finite and
    from the run (no section reports an error in its place), both files are written,
    nothing is left running. Floors are for ``make bench`` (results.md says met or not).
    """
    out = tmp_path / 'bench'
    result = subprocess.run([sys.executable, '-m', 'anat_bench.benchmark', *SMOKE,
                             '--out', str(out)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    results = json.loads((out / 'results.json').read_text())
    assert results['machine']['cores'] >= 1 and results['quick'] is True
    assert results['layouts'] == ['composed']
    cores = results['cores']
    for key in ('anat5', 'anat7'):
        rows = cores[key]['rows']
        assert all(0.0 < row['min_us'] <= row['us'] <= row['max_us'] for row in rows.values())
        assert measured(cores[key], 'law_ratio', 'plant_ratio'), cores[key]
    assert [c['joints'] for c in cores['chains']] == [10, 20, 30]
    assert [(p['layout'], p['executor']) for p in results['pingpong']] == [
        ('composed', 'events')]
    for ping in results['pingpong']:
        assert measured(ping, 'on_time_fraction', 'rtt_p50_ms', 'rtt_p99_ms'), ping
        assert ping['answered'] > 0, ping
    assert set(results['loop']) == set(results['rates']) == {'composed'}
    assert set(results['lockstep']) == {'composed', 'composed_recorded'}
    loop = results['loop']['composed']
    assert measured(loop, 'on_time_fraction', 'command_latency_p50_ms',
                    'command_latency_p99_ms', 'max_joint_error_rad'), loop
    assert loop['ticks_recorded'] > 0 and loop['rate_hz'] == 250.0
    sweep = results['rates']['composed']['on_time_by_rate']
    assert sweep == {'250': loop['on_time_fraction']}, sweep  # quick: the loop's own run
    for lock in results['lockstep'].values():  # the loop alone, and with its bag
        assert measured(lock, 'real_time_factor') and lock['ticks'] == lock['expected_ticks'], \
            lock
    assert 'anat_record' in results['lockstep']['composed_recorded']['cpu']
    for run in results['serial']['link']:  # the link alone, against the wire limit
        assert measured(run, 'fraction_of_wire', 'round_trip_p50_ms', 'round_trip_p99_ms')
        assert run['crc_errors'] == 0, run
    assert [r['baud'] for r in results['serial']['link']] == [115200, 1_000_000]
    closed = results['serial']['closed_loop']  # through the bridge
    assert list(closed) == ['250'], closed
    assert measured(closed['250'], 'on_time_fraction', 'round_trip_p50_ms',
                    'max_joint_error_rad'), closed
    for mode, run in results['firmware'].items():  # the C firmware under simavr
        assert measured(run, 'mcu_cycles_per_s', 'states_per_s', 'hub_load', 'joint_load'), (
            mode, run)
        # The profile's awake cycles add up to the load the harness counts from the
        # sleeping ones, and the protocol and the SPI pass each take a part of them.
        parts = run['hub_parts']
        assert abs(sum(parts.values()) - run['hub_load']) < 0.002, (parts, run['hub_load'])
        assert parts['protocol'] > 0.05 and parts['spi_pass'] > 0.05, parts
    assert set(results['firmware']) == {'lockstep', 'realtime'}
    text = (out / 'results.md').read_text()
    assert '## 7. The C firmware under simavr' in text and "The hub's load by part" in text
    for heading in ('## 1.', '## 2.', '## 3.', '## 4.', '## 5.', '## 6.', '## Floors'):
        assert heading in text
    assert not leftover_processes('anat_bench_') and not leftover_processes('pingpong_cli')


def test_an_unknown_layout_is_refused_with_the_choices():
    """--layouts names only known layouts: otherwise exit 2 and the list to choose from."""
    result = subprocess.run([sys.executable, '-m', 'anat_bench.benchmark', '--layouts',
                             'composed,threads'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "choose from ['composed', 'processes', 'one_process']" in result.stderr
