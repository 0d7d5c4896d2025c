"""The fused batch entry: each variant bit for bit its single fused run (engines/fused_batch.py)."""

import numpy as np
import pytest

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.engines.fused_batch import run_fused_batch
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.errors import DtwinError
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.synthetic.demo_ride import synthetic_ride

pytestmark = pytest.mark.slow  # compiles the parallel batch kernel

CONFIG = load_config()
DT_S, SPR = rates(CONFIG)


def _coarser_battery_maps(models):
    """The same pack on a 6-point SoC axis: other map sizes, same numba types."""
    bp = models.battery
    soc = np.linspace(bp.soc_axis[0], bp.soc_axis[-1], 6)
    maps = {name: np.interp(soc, bp.soc_axis, getattr(bp, name)) for name in (
        'ocv_v', 'r_s_discharge_ohm', 'r_p_discharge_ohm', 'tau_p_discharge_s',
        'r_s_charge_ohm', 'r_p_charge_ohm', 'tau_p_charge_s')}
    return models._replace(battery=bp._replace(soc_axis=soc, **maps))


def _variants():
    variants = [build_models(CONFIG.with_overrides({'*': {'sprocket_ratio': ratio}}))
                for ratio in (3.5, 4.5)]
    variants.append(build_models(CONFIG.with_overrides({'battery': {'capacity_ah': 60.0}})))
    variants.append(_coarser_battery_maps(build_models(CONFIG)))
    return variants


@pytest.mark.parametrize('follow', [False, True])
def test_each_variant_is_its_single_fused_run(follow):
    drive = synthetic_ride(40.0)
    if follow:  # the rider model follows a target speed
        drive.target_speed_mps = np.minimum(np.arange(drive.rider_steps) * 1.5, 18.0)
    request = RunRequest(None, drive, DT_S, SPR, record_every=7)
    variants = _variants()
    batch = run_fused_batch(variants, request, threads=2)
    assert len(batch) == len(variants)
    for models, got in zip(variants, batch, strict=True):
        single = run_fused(models, drive, DT_S, SPR, record_every=7)
        assert np.array_equal(got.channels, single.channels)
        assert got.energy_j == single.energy_j
        assert got.steps == single.steps
    # the variants really differ: a longer pack range means less SoC used for the same ride
    soc_used = [b['soc'][0] - b['soc'][-1] for b in batch]
    assert soc_used[2] < soc_used[0] and soc_used[0] != soc_used[1]


def test_a_variant_of_another_type_is_refused_in_one_line():
    models = build_models(CONFIG)
    other = models._replace(vehicle=models.vehicle._replace(mass_kg=np.array([300.0])))
    with pytest.raises(DtwinError, match=r'^batch variant 1: vehicle\.mass_kg is .*separate'):
        run_fused_batch([models, other], RunRequest(None, synthetic_ride(2.0), DT_S, SPR))
    with pytest.raises(DtwinError, match='no variants'):
        run_fused_batch([], RunRequest(None, synthetic_ride(2.0), DT_S, SPR))


def test_variants_may_start_from_their_own_state_but_not_ride_other_inputs():
    models = build_models(CONFIG)
    base = synthetic_ride(20.0)
    warm = synthetic_ride(20.0, initial_soc=0.5)
    request = RunRequest(None, base, DT_S, SPR, record_every=10)
    got = run_fused_batch([models, models], request, drives=[base, warm])
    for drive, result in zip((base, warm), got, strict=True):
        single = run_fused(models, drive, DT_S, SPR, record_every=10)
        assert np.array_equal(result.channels, single.channels)
    assert got[1]['soc'][0] < got[0]['soc'][0]
    windy = synthetic_ride(20.0)
    windy.headwind_mps = windy.headwind_mps + 1.0
    with pytest.raises(DtwinError, match='^batch variant 1: ride input headwind_mps differs'):
        run_fused_batch([models, models], request, drives=[base, windy])
