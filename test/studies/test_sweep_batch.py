"""`dtwin sweep --batch N`: the same rows as one task per variant and ride (studies/sweep.py)."""

from __future__ import annotations

import pickle

from dtwin_ros.studies.spec import load_spec
from dtwin_ros.studies.sweep import run_study, study_tasks


def test_batched_study_gives_the_same_rows(tmp_path, short_cycle):
    spec_path = tmp_path / 'spec.yaml'
    spec_path.write_text(f'rides: [{short_cycle}]\nto_cutoff: false\n'
                         'vary:\n  battery.capacity_ah: [30, 45, 60]\n')
    spec = load_spec(spec_path)
    tasks, _ = study_tasks(spec, batch=2)
    assert len(tasks) == 2 + 2  # performance runs and the ride, each in 2 batches (2 + 1)
    plain = run_study(spec, tmp_path / 'plain', workers=0)
    batched = run_study(spec, tmp_path / 'batched', workers=0, batch=2)
    assert [(r['variant'], r['ride']) for r in batched] == [(r['variant'], r['ride'])
                                                            for r in plain]
    for a, b in zip(plain, batched, strict=True):
        assert pickle.dumps(sorted(a.items())) == pickle.dumps(sorted(b.items()))
    assert plain[0]['soc_end'] < plain[2]['soc_end']
