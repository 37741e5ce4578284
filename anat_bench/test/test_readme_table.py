"""README's benchmark table is the latest bench/results.json."""

from __future__ import annotations

import json
from pathlib import Path

from anat_bench.readme_table import BEGIN, END, readme_text, table

ROOT = Path(__file__).resolve().parents[2]


def test_readme_shows_the_latest_benchmark():
    """The block between the markers is the table of bench/results.json, as make docs writes."""
    readme = (ROOT / 'README.md').read_text(encoding='utf-8')
    results = json.loads((ROOT / 'bench' / 'results.json').read_text(encoding='utf-8'))
    assert BEGIN in readme and END in readme
    assert readme_text(readme, results) == readme, 'README is not bench/results.json: make docs'


def test_the_table_has_a_row_per_measured_run():
    """Each layout, ping-pong and the bridge run measured is a row, with its figures."""
    results = {'machine': {'cpu_model': 'CPU', 'cores': 2, 'date': 'today'},
               'loop': {'composed': {'on_time_fraction': 0.995, 'command_latency_p50_ms': 0.4,
                                     'command_latency_p99_ms': 1.0, 'cpu': {'a': 0.5}}},
               'pingpong': [{'layout': 'processes', 'executor': 'events',
                             'on_time_fraction': 0.999, 'rtt_p50_ms': 0.25,
                             'rtt_p99_ms': 0.41}]}
    text = table(results)
    assert '| 1 kHz closed loop, composed' in text and '99.50 %' in text
    assert '| bare middleware, 1 kHz ping-pong, processes | 99.9 % | 0.25 / 0.41' in text
    assert 'bridge' not in text and 'CPU, 2 cores, today' in text
