"""``anat_benchmark --quick``: every section runs and writes both result files."""

from __future__ import annotations

import json
import subprocess
import sys

from anat_ros_util.processes import leftover_processes


def test_quick_benchmark_runs_every_section(tmp_path):
    """The quick variant: every section (cores .. serial, firmware); JSON and markdown.

    A smoke test, not a measurement: it checks that each figure is there and sane, not
    that a floor is met (that is for ``make bench`` on a quiet machine).
    """
    out = tmp_path / 'bench'
    result = subprocess.run([sys.executable, '-m', 'anat_bench.benchmark', '--quick',
                             '--out', str(out)], capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stderr[-2000:]
    results = json.loads((out / 'results.json').read_text())
    assert results['machine']['cores'] >= 1 and results['quick'] is True
    cores = results['cores']
    for key in ('anat5', 'anat7'):
        rows = cores[key]['rows']
        assert all(0.0 < row['min_us'] <= row['us'] <= row['max_us'] for row in rows.values())
        assert 0.5 < cores[key]['law_ratio'] < 20 and 0.5 < cores[key]['plant_ratio'] < 20
    assert [c['joints'] for c in cores['chains']] == [10, 20, 30]
    assert len(results['pingpong']) == 4
    assert all(p['answered'] > 0 for p in results['pingpong']), results['pingpong']
    assert 'on_time_fraction' in results['loop']['composed'], results['loop']
    for layout, loop in results['loop'].items():
        if layout != 'composed' and 'never tracked' in loop.get('error', ''):
            # A measured outcome on an overloaded machine (the FIFO loop processes
            # starve the IK), reported as such; the default layout must have figures.
            assert loop['rate_hz'] > 0, loop
            continue
        assert 0.0 < loop['on_time_fraction'] <= 1.0, (layout, loop)  # a figure, no floor
        assert 0.0 < loop['command_latency_p50_ms'] <= loop['command_latency_p99_ms']
        assert 0.0 <= loop['max_joint_error_rad'] < 3.0  # a figure: real-time tracking
        # bounds are the graph tests' (test_ros_graph.py), on a layout and rate CI holds
    assert set(results['rates']) == set(results['loop'])
    for layout, lock in results['lockstep'].items():
        assert lock['ticks'] == lock['expected_ticks'], layout
        # A figure, no floor: 0.08 x for one process on cores 8 x slower than quiet.
        assert lock['real_time_factor'] > 0.0, layout
    for run in results['serial']['link']:  # the link alone, against the wire limit
        assert 0.0 < run['fraction_of_wire'] <= 1.1 and run['crc_errors'] == 0, run
        assert 0.0 < run['round_trip_p50_ms'] <= run['round_trip_p99_ms'], run
    assert [r['baud'] for r in results['serial']['link']] == [115200, 1_000_000]
    closed = results['serial']['closed_loop']  # through the bridge
    for rate, loop in closed.items():
        if 'error' in loop:
            # A measured outcome too: a run that does not finish in its time is reported
            # in results.md as such.
            assert loop['error'].strip(), (rate, loop)
            continue
        assert 0.0 < loop['on_time_fraction'] <= 1.0, (rate, loop)
        assert 0.0 <= loop['max_joint_error_rad'] < 3.0, (rate, loop)
    assert any('error' not in loop for loop in closed.values()), closed
    for mode, run in results['firmware'].items():  # the C firmware under simavr
        assert 'error' not in run, (mode, run)
        assert run['mcu_cycles_per_s'] > 0 and run['states_per_s'] > 0, run
        assert 0.0 < run['hub_load'] <= 1.0 and 0.0 < run['joint_load'] <= 1.0, run
        # The profile's awake cycles add up to the load the harness counts from the
        # sleeping ones, and the protocol and the SPI pass each take a part of them.
        parts = run['hub_parts']
        assert abs(sum(parts.values()) - run['hub_load']) < 0.002, (parts, run['hub_load'])
        assert parts['protocol'] > 0.05 and parts['spi_pass'] > 0.05, parts
    text = (out / 'results.md').read_text()
    assert '## 7. The C firmware under simavr' in text and "The hub's load by part" in text
    for heading in ('## 1.', '## 2.', '## 3.', '## 4.', '## 5.', '## 6.', '## Floors'):
        assert heading in text
    assert not leftover_processes('anat_bench_') and not leftover_processes('pingpong_cli')
