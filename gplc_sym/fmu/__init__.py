"""FMI 2.0 FMUs from CasADi models: the model contract, modelDescription.xml, the build.

The C side lives next to this file: model.h (the contract), fmi2.c (the one hand-written,
model-agnostic FMI implementation) and fmu_runner.c (a Python-free driver for tests).
"""

from .contract import ModelInfo, Variable
from .description import model_description
from .package import BuildError, build_fmu, build_runner, compile_flags

__all__ = ["ModelInfo", "Variable", "model_description", "BuildError", "build_fmu", "build_runner",
           "compile_flags"]
