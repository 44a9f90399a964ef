"""A controller FMU of a user's own System (not agents): the general framework through FMI."""

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from gplc_sym import Controller
from gplc_sym.fmu.products import build_controller_fmu

from test_core import moving_circle_system, pendulum


def _instance(path, tmp_path, start=None):
    md = fmpy.read_model_description(str(path))
    unzipdir = fmpy.extract(str(path), str(tmp_path / "unzipped"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="law")
    fmu.instantiate()
    fmu.setupExperiment(startTime=start or 0.0)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vr


def test_moving_circle_controller_fmu_equals_the_law(tmp_path):
    """Time-dependent constraint: the FMU's clock is the law's t."""
    controller = Controller(moving_circle_system())
    path = build_controller_fmu(controller, tmp_path / "circle.fmu")
    assert validate_fmu(str(path)) == []
    fmu, vr = _instance(path, tmp_path)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    q, qd, t, h = np.array([3.5, 2.0]), np.array([0.4, -1.1]), 0.0, 0.35
    for _ in range(2):
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
    fmu.setReal([vr["q[0]"], vr["q[1]"], vr["qd[0]"], vr["qd[1]"]], [*q, *qd])
    got = fmu.getReal([vr["f_c[0]"], vr["f_c[1]"], vr["active_count"], vr["constraint[0].lambda"]])
    law = controller(q, qd, t)
    assert law.active.tolist() == [1.0]
    np.testing.assert_allclose(got, [*law.f_c, 1.0, law.lam[0]], rtol=1e-12, atol=1e-12)
    fmu.terminate()
    fmu.freeInstance()


def test_pendulum_controller_fmu_takes_its_parameters_by_name(tmp_path):
    controller = Controller(pendulum())
    path = build_controller_fmu(controller, tmp_path / "pendulum.fmu")
    fmu, vr = _instance(path, tmp_path)
    fmu.setReal([vr["L"], vr["m"]], [1.5, 4.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    q, qd = np.array([1.0, -1.2]), np.array([0.3, 0.2])
    fmu.setReal([vr["q[0]"], vr["q[1]"], vr["qd[0]"], vr["qd[1]"]], [*q, *qd])
    got = fmu.getReal([vr["f_c[0]"], vr["f_c[1]"]])
    law = controller(q, qd, 0.0, controller.system.parameter_vector({"L": 1.5, "m": 4.0}))
    np.testing.assert_allclose(got, law.f_c, rtol=1e-12)
    fmu.terminate()
    fmu.freeInstance()
