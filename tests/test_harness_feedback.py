"""The feedback law's view of the outputs (biped7.fmu.OutputView) and the fast step calls: the same
values as fmpy's own getters, each view independent of later steps, bad law output named."""
import numpy as np
import pytest

import biped7
from biped7.fmu import Instance, OutputView, load


def test_view_equals_fmpy_getters_and_stays_valid():
    info = load()
    inst = Instance(info)
    try:
        inst.initialize(knee="CK", contact_left="flat", contact_right="none", start={"q3": 0.3, "q4": 0.2},
                        params={}, inputs=[0.5, -1, 2, -2, 1, -0.5])
        y0 = inst.output_view()
        # fmpy's own (slow, list-converting) getters as the reference
        ref_real = inst.fmu.getReal(inst._vr_real)
        ref_bool = inst.fmu.getBoolean(inst._vr_bool)
        ref_int = inst.fmu.getInteger(inst._vr_int)
        assert isinstance(y0, OutputView) and set(y0) == set(info.outputs) and len(y0) == len(info.outputs)
        assert [y0[n] for n in inst._out_real] == list(ref_real)
        assert [y0[n] for n in inst._out_bool] == [bool(b) for b in ref_bool]
        assert [y0[n] for n in inst._out_int] == list(ref_int)
        assert type(y0["q1"]) is float and type(y0["contact_ok_L"]) is bool and type(y0["mode_left"]) is int
        np.testing.assert_array_equal(y0.array(("q1", "dq6", "FzL")), [ref_real[inst._out_real.index(n)]
                                                                       for n in ("q1", "dq6", "FzL")])
        with pytest.raises(KeyError, match="only Real"):
            y0.array(("q1", "contact_ok_L"))
        with pytest.raises(KeyError):
            y0["no_such_output"]
        snapshot = y0.copy()
        assert type(snapshot) is dict and snapshot == dict(y0)
        inst.do_step(0.0, 0.01)
        y1 = inst.output_view()
        assert y1["q1"] != snapshot["q1"]            # the robot moved ...
        assert dict(y0) == snapshot                  # ... and the earlier view still says where it was
        assert inst.outputs() == dict(y1)
    finally:
        inst.free()


def test_fast_calls_raise_with_the_fmu_reason():
    inst = Instance(load())
    try:
        inst.initialize(knee="RK", contact_left="flat", contact_right="flat", start=None, params={})
        with pytest.raises(biped7.SimulationError, match="Gamma1"):
            inst.set_inputs([np.nan, 0, 0, 0, 0, 0])
    finally:
        inst.free()


@pytest.mark.parametrize("bad,words", [(lambda t, y: [1.0] * 5, "shape"),
                                       (lambda t, y: [0, 0, np.inf, 0, 0, 0], "NaN or Inf"),
                                       (lambda t, y: "six", "cannot be read")])
def test_law_output_checked(bad, words):
    with pytest.raises(ValueError, match=words):
        biped7.simulate(0.002, torques=bad)


def test_lqr_law_on_a_view_equals_the_dict_form():
    from biped7 import poses
    mode = dict(knee="RK", contact_left="flat", contact_right="none")
    start = poses.one_leg_stance("RK")
    ctrl = biped7.lqr(start, **mode)
    inst = Instance(load())
    try:
        inst.initialize(start={**start, "dq6": 0.5}, params={}, inputs=ctrl.Gamma_eq, **mode)
        inst.do_step(0.0, 0.01)
        y = inst.output_view()
        g_view = ctrl(0.01, y)
        g_dict = ctrl.Gamma_eq - ctrl.K @ ctrl.state(dict(y))      # the minimal-coordinate form
        np.testing.assert_allclose(g_view, g_dict, rtol=1e-12, atol=1e-12)
        assert np.max(np.abs(g_view - ctrl.Gamma_eq)) > 1e-3      # the push is felt
    finally:
        inst.free()
