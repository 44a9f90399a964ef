"""gplc-sym: constraint-defined control of multi-agent robots.

Behaviour is written as symbolic constraints g(q, t) <= c or == c; each active constraint is
stabilized as a second-order oscillator and the control force comes from one linear KKT solve
per instant (Gauss's principle of least constraint). The same CasADi expressions drive the
Python reference simulator and the generated C inside the FMUs.
"""

__version__ = "0.1.0"

from .constraint import Constraint, Row, stabilized_row
from .system import System
from .kkt import Controller, kkt_step_numpy

__all__ = ["Constraint", "Row", "stabilized_row", "System", "Controller", "kkt_step_numpy", "__version__"]
