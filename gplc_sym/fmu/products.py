"""Which FMU a law needs, where it lives, and building it once.

An FMU depends only on the structure of a law (the formulation and number of agents, or the
System): parameter values and the initial state are FMU parameters, so one build serves every
scenario of that shape, and a parameter sweep never rebuilds. `gplc simulate --backend fmu-*`
keeps its FMUs in a cache folder keyed by a hash of everything they are made of; `gplc build`
writes one wherever the user asks, with the scenario's values as the FMU's defaults.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from functools import lru_cache
from pathlib import Path

import casadi as ca

from .. import __version__
from ..codegen import generate_bundle
from ..formulations import NAMES as FORMULATIONS, Structure
from ..progress import progress
from ..laws import Law, agent_controller, controller_law, law_of, neutral
from . import description, models, package
from .contract import ModelInfo
from .package import FMI_HEADERS, Sources, build_fmu, compile_flags, fmu_files, fmu_sources

KINDS = ("cs", "me", "controller", "plant")
GENERATOR = f"gplc-sym {__version__} / CasADi {ca.__version__}"


def cache_dir() -> Path:
    """Per-user cache of built FMUs (XDG_CACHE_HOME respected, as every Linux tool does)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "gplc-sym" / "fmus"


def identifier(law: Law, kind: str) -> str:
    """gplc_<system>_<kind>, e.g. gplc_component_centralized_n2_cs or gplc_pendulum_plant."""
    return f"gplc_{law.controller.system.name}_{kind}"


def model_for(law: Law, kind: str) -> tuple[ModelInfo, list[ca.Function]]:
    """The model of `kind` of a law; its parameter and initial-state defaults are the law's."""
    if kind not in KINDS:
        raise ValueError(f"unknown FMU kind {kind!r}; expected one of {KINDS}")
    ident = identifier(law, kind)
    if getattr(law.controller, "structure", None) is not None and law.controller.structure.engine == "crowd":
        info, functions = models.crowd_plant(law, ident, GENERATOR) if kind == "plant" else \
            models.crowd(law, kind, ident, GENERATOR)
        return _stamped(info, functions[0]), functions
    if kind == "plant":
        info, fn = models.plant(law, ident, GENERATOR)
    elif kind == "controller":
        info, fn = models.controller_only(law, ident, GENERATOR)
    else:
        info, fn = models.closed_loop(law, kind, ident, GENERATOR)
    return _stamped(info, fn), [fn]


def _stamped(info: ModelInfo, fn: ca.Function) -> ModelInfo:
    """`info` whose generator line (the banner of the generated C) names the exact model."""
    digest = hashlib.sha256(fn.serialize().encode()).hexdigest()
    return dataclasses.replace(info, generator=f"{GENERATOR}; model sha256 {digest}")


def cached_build(info: ModelInfo, functions: list[ca.Function], step: float = 0.005) -> Path:
    """The FMU of (info, functions), from the cache when it holds one built from the same inputs.

    The key (cache_key) hashes the compiler flags, every file of sources/ and the source text
    of the modules that write the description and the archive (WRITERS). That covers everything
    the FMU holds: the library is compiled from sources/ with those flags, and
    modelDescription.xml is written by description.py from (info, GUID, step, stop_time), all
    of which the GUID in config.h hashes, with every other source. So a hit never writes the
    description (70 MB for 10 000 agents), and a changed wrapper, model or writer never serves
    an old FMU.
    """
    sources = fmu_sources(info, functions, step=step)
    path = cache_dir() / f"{info.identifier}-{cache_key(sources)}.fmu"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        with progress(None, f"building FMU {info.identifier} (first use; cached in {path.parent})"):
            build_fmu(info, functions, path, step=step, sources=sources)
    return path


WRITERS = (description.__file__, package.__file__)
"""The modules that write an FMU from its sources: its description and its archive."""


def cache_key(sources: Sources) -> str:
    """16 hex digits of the SHA-256 of the compiler flags, the source text of WRITERS and
    every file of `sources` (cached_build)."""
    digest = hashlib.sha256(repr(compile_flags(bundle=True)).encode())
    for writer in WRITERS:
        digest.update(b"\0" + Path(writer).read_bytes())
    for name, text in sorted(sources.files.items()):
        digest.update(f"\0{name}\0{text}".encode())
    return digest.hexdigest()[:16]


def cached_fmu(law: Law, kind: str, step: float = 0.005) -> Path:
    """The FMU a run of `law` uses, built on first use and reused after.

    It is built from the neutral law (defaults, zero initial state): values are set per run.
    Agent laws are memoized per (formulation, N, kind) and process, so a sweep does not even
    regenerate C to find its FMU.
    """
    if law.is_agents:
        return _cached_agent_fmu(law.controller.structure, kind, step, str(cache_dir()))
    return cached_build(*model_for(neutral(law), kind), step=step)


@lru_cache(maxsize=None)
def _cached_agent_fmu(structure: Structure, kind: str, step: float, directory: str) -> Path:
    return cached_build(*model_for(agent_law(structure), kind), step=step)


def agent_law(structure: Structure | str, n_agents: int | None = None) -> Law:
    """The neutral law of N agents of a Structure or formulation (the paper's defaults)."""
    return controller_law(agent_controller(structure, n_agents))


class FMUExistsError(FileExistsError):
    """The FMU to build is already there and the user did not ask to replace it."""


def build_for_scenario(scenario, kind: str, out_dir: Path, force: bool = False) -> Path:
    """`gplc build`: the FMU of `kind` for the scenario, its values as defaults (the duration as the
    DefaultExperiment's stopTime, so an importer runs the scenario's time), in out_dir."""
    info, functions = model_for(law_of(scenario), kind)
    out = Path(out_dir) / f"{info.identifier}.fmu"
    if out.exists() and not force:
        raise FMUExistsError(f"{out}: exists; pass --force to overwrite it")
    out.parent.mkdir(parents=True, exist_ok=True)
    return build_fmu(info, functions, out, step=scenario.step, stop_time=scenario.duration)


GENERATED = Path(__file__).resolve().parents[2] / "generated"
"""The repository's folder of emitted code (a checkout's, not an installed package's)."""
HAND_WRITTEN = frozenset({"build.sh", *FMI_HEADERS, *(p.name for p in Path(__file__).parent.glob("*.[ch]"))})
"""FMU sources that are not emitted per system: they live in gplc_sym/fmu/ or come from fmpy."""


def generated_files(formulation: str, n_agents: int) -> dict[str, str]:
    """What the toolchain emits for one multi-agent system, by path under generated/<system>/:
    the KKT step as C, and the generated files of its closed-loop co-simulation FMU."""
    law = agent_law(formulation, n_agents)
    controller, name = law.controller, law.controller.system.name
    digest = hashlib.sha256(controller.step.serialize().encode()).hexdigest()
    banner = (f"{name}_kkt_step: the GPLC KKT step of {n_agents} agents, {formulation}\n"
              f"{GENERATOR}; system sha256 {digest}\n"
              f"(q, qd, t, p) -> (qdd, lam, f_c, active, regularized, g, f, dropped)")
    files = generate_bundle([controller.step], f"{name}_kkt_step", banner)
    info, functions = model_for(law, "cs")
    for path, text in fmu_files(info, functions).items():
        base = path.rsplit("/", 1)[-1]
        if base not in HAND_WRITTEN:
            files[f"fmu_cs/{base}"] = text
    return {f"{name}/{path}": text for path, text in files.items()}


def paper_generated_files() -> dict[str, str]:
    """generated/'s committed content: the paper's two-robot systems in every formulation."""
    return {path: text for f in FORMULATIONS for path, text in generated_files(f, 2).items()}


def write_generated(root: Path = GENERATED) -> list[Path]:
    """Regenerate generated/ (`python -m gplc_sym.fmu.products`); unchanged files keep their mtime."""
    written = []
    for rel, text in paper_generated_files().items():
        path = Path(root) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


if __name__ == "__main__":
    for path in write_generated():
        print(path)


def build_controller_fmu(controller, out: Path) -> Path:
    """A controller-only FMU of any law built with the Python API (a Controller of a System)."""
    info, functions = model_for(controller_law(controller), "controller")
    return build_fmu(info, functions, Path(out))
