"""A pulse that the cycler's voltage limit cut short is skipped with a warning, not fatal."""

import shutil
from pathlib import Path

import pytest

from dtwin_ros.characterisation.hppc import fit_directory
from dtwin_ros.errors import DtwinError

PANASONIC = Path(__file__).resolve().parents[2] / 'data/real/panasonic_18650pf_10C/hppc'


def test_cut_short_pulse_is_named_and_skipped(tmp_path):
    for name in ('hppc_soc025.csv.gz', 'hppc_soc030.csv.gz'):
        shutil.copy(PANASONIC / name, tmp_path / name)
    result = fit_directory(tmp_path)
    warnings = [n for n in result.notes if n.startswith('WARNING')]
    assert len(warnings) == 1
    # the 6 C (17.4 A) pulse at 25 % hits 2.5 V after 1.7 s
    assert 'hppc_soc025.csv.gz: pulse at t = 4850.171 s (+17.4 A)' in warnings[0]
    assert 'ends at 2.499 V' in warnings[0] and 'not fitted' in warnings[0]
    at_25 = [p for p in result.pulses if p.soc == pytest.approx(0.25)]
    at_30 = [p for p in result.pulses if p.soc == pytest.approx(0.30)]
    # the other pulses of the step are fitted (1-4 C; 0.5 C is under the 10 % detection threshold)
    assert len(at_25) == len(at_30) - 1 == 3
    assert all(p.r_s_ohm > 0 for p in at_25)


def test_a_file_of_short_pulses_only_is_refused(tmp_path):
    lines = ['time_s,current_a,voltage_v'] + [f'{0.5 * k:.1f},0,3.6' for k in range(40)]
    lines += [f'{20 + 0.1 * k:.1f},5,3.4' for k in range(5)]  # one pulse of 5 samples
    lines += [f'{21 + 0.5 * k:.1f},0,3.59' for k in range(40)]
    lines.insert(3, '0.5,0,3.6')  # a repeated stamp: the uneven-sampling reader
    (tmp_path / 'hppc_soc050.csv').write_text('\n'.join(lines) + '\n')
    (tmp_path / 'hppc_soc060.csv').write_text('\n'.join(lines) + '\n')
    with pytest.raises(DtwinError, match=r'hppc_soc050.csv: pulse at t = 20.000 s \(\+5 A\) '
                                         'lasts 0.90 s in 5 samples'):
        fit_directory(tmp_path)
