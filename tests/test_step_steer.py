"""The thesis' step-steer manoeuvre, section 4.6, Figs. 4.9-4.12 (examples/step_steer.py)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import lsdiff_env
from lsdiff_env import DiffMode

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "step_steer.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("step_steer", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tel(example):
    return example.run()


def window(tel, t0, t1):
    return (tel.t >= t0) & (tel.t < t1)


def test_locked_before_and_after_the_step_until_4_s(tel):
    # Fig. 4.9-4.11, first phase: W21 = W22, |Tf| <= ks p, Fx21 > Fx22 in the left turn
    w = window(tel, 0.0, 4.0)
    assert np.all(tel.mode[w] == DiffMode.LOCKED)
    np.testing.assert_array_equal(tel.omega[w, 2], tel.omega[w, 3])
    assert np.all(np.abs(tel.Tf[w]) <= tel.Tf_max[w])
    turning = window(tel, 2.0, 4.0)
    assert np.all(tel.Fx[turning, 2] > tel.Fx[turning, 3])
    assert np.all(tel.r[turning] > 0.1)


def test_slipping_while_p_falls(tel):
    # second phase: the clutch slips, W21 < W22 and |Tf| = kc p, still Fx21 > Fx22
    kc = lsdiff_env.get_preset("f1").differential.kc
    w = window(tel, 5.0, 8.0)
    assert np.all(tel.mode[w] == DiffMode.SLIP_22)
    assert np.all(tel.omega[w, 2] < tel.omega[w, 3])
    np.testing.assert_allclose(np.abs(tel.Tf[w]), kc * tel.p[w], rtol=1e-12)
    assert np.all(tel.Fx[w, 2] > tel.Fx[w, 3])


def test_open_from_8_to_11_s(tel):
    # third phase: p = 0, equal drive forces, the outer wheel pulls ahead
    w = window(tel, 8.5, 10.99)
    assert np.all(tel.p[w] == 0.0) and np.all(tel.Tf[w] == 0.0)
    np.testing.assert_allclose(tel.Fx[w, 2], tel.Fx[w, 3], rtol=0.01)
    gap = tel.omega[w, 3] - tel.omega[w, 2]
    assert np.all(gap > 0) and gap[-1] > gap[0]


def test_locked_again_after_11_s_with_few_switches(tel):
    w = window(tel, 11.05, 14.0)
    assert np.all(tel.mode[w] == DiffMode.LOCKED)
    np.testing.assert_array_equal(tel.omega[w, 2], tel.omega[w, 3])
    # locked -> slipping once, open stays slipping, slipping -> locked once: no chatter
    assert tel.mode_switches == 2


def test_locking_at_11_s_conserves_the_axle_angular_momentum(tel):
    # the slipping axle locks at the zero crossing of W21 - W22 with the two speeds merged
    # into their mean (equal half-axle inertias): the mean, i.e. the axle's angular momentum,
    # moves by an ordinary one-step increment while the speed difference collapses
    k = int(np.argmax((tel.t > 10.9) & (tel.mode == DiffMode.LOCKED)))
    mean = tel.omega[:, 2:].mean(axis=1)
    gap = tel.omega[:, 3] - tel.omega[:, 2]
    assert gap[k - 1] > 0.3 and gap[k] == 0.0
    step = abs(mean[k] - mean[k - 1])
    usual = np.abs(np.diff(mean[k - 50:k + 50])).max()
    assert step <= usual and step < 0.01 * gap[k - 1]


def test_energy_balance_over_the_manoeuvre(tel):
    e = tel.energy
    residual = e["engine"] - (e["kinetic_end"] - e["kinetic_start"]) - sum(
        e[k] for k in ("tyre", "clutch", "brake", "aero", "shift"))
    assert e["shift"] > 0  # the automatic gearbox shifted up on the way
    assert abs(residual) < 0.005 * e["engine"]


def test_the_example_draws_figures_4_9_to_4_12(example, tel, tmp_path):
    paths = example.plot(tel, tmp_path)
    assert [p.name.split("_")[1] for p in paths] == ["9", "10", "11", "12"]
    assert all(p.stat().st_size > 10_000 for p in paths)
