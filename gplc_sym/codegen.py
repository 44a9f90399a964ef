"""Every CasADi-to-C call of the project.

One bundle is one C translation unit (`<name>.c`) plus its declarations (`<name>.h`), both
written by `casadi.CodeGenerator`, behind a banner comment that names who made them. The text
is a pure function of the CasADi Functions, the name and the banner (no timestamps, no paths),
so regenerating a committed bundle gives the same bytes and a test can compare them. One edit
is made to CasADi's text: its fmax / fmin helpers are written out (_inline_min_max).

Only CasADi's self-contained linear solvers generate C. The others (csparse, lapack*, mumps,
symbolicqr ...) still "generate", but as a line `#error ... does not support code generation`
that only the C compiler reports, far from the cause; `generate_bundle` refuses them here.
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

# The C types are pinned instead of left to the CasADi build (CASADI_INT_TYPE), so the bundle's
# signatures never depend on how CasADi was compiled. `with_header`: the wrapper compiles
# against CasADi's own declarations, so a type mismatch between the two translation units
# cannot go unnoticed. `with_export` off: which symbols a shared library exports is decided by
# the build (-fvisibility=hidden), not by the bundle.
CODEGEN_OPTIONS: dict[str, object] = {
    "casadi_real": "double",
    "casadi_int": "long long int",
    "with_header": True,
    "with_export": False,
    "mex": False,
    "main": False,
    "cpp": False,
    "verbose": True,
}

ALLOWED_SOLVERS = "MX solve(A, b, 'qr' | 'ldl' | 'lsqr') and SX solve(A, b)"

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class CodegenError(ValueError):
    """The CasADi Functions cannot become self-contained C."""


def generate_bundle(functions: Sequence[ca.Function], name: str, banner: str) -> dict[str, str]:
    """Return `{"<name>.c": text, "<name>.h": text}` for the given Functions.

    CasADi writes the header only through `generate()` to a directory, so both files are
    generated into a scratch directory and read back; nothing of that directory's path ends
    up in the text.
    """
    _check_name(name)
    if not functions:
        raise CodegenError(f"bundle {name}: no functions to generate")
    generator = ca.CodeGenerator(f"{name}.c", dict(CODEGEN_OPTIONS))
    for function in functions:
        generator.add(function)
    with tempfile.TemporaryDirectory(prefix="gplc-codegen-") as scratch:
        generator.generate(f"{scratch}/")
        texts = {
            f"{name}.{suffix}": (Path(scratch) / f"{name}.{suffix}").read_text(encoding="utf-8")
            for suffix in ("c", "h")
        }
    _check_self_contained(texts[f"{name}.c"], name)
    texts[f"{name}.c"] = _inline_min_max(texts[f"{name}.c"])
    comment = banner_comment(banner)
    return {file: comment + text for file, text in texts.items()}


def generate_c(functions: Sequence[ca.Function], name: str, banner: str) -> str:
    """Return the C source text of the bundle (its header is `generate_bundle`'s second file)."""
    return generate_bundle(functions, name, banner)[f"{name}.c"]


def write_bundle(functions: Sequence[ca.Function], directory: Path, name: str, banner: str) -> list[Path]:
    """Write `<name>.c` and `<name>.h` into `directory`; return both paths.

    A file whose content is already right is not rewritten, so its mtime stays and a build
    tool does not recompile what did not change.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for file, text in generate_bundle(functions, name, banner).items():
        path = directory / file
        data = text.encode("utf-8")
        if not path.is_file() or path.read_bytes() != data:
            path.write_bytes(data)
        paths.append(path)
    return paths


# CasADi's casadi_fmax / casadi_fmin call libm's fmax / fmin in C99, and no compiler inlines
# those without -ffinite-math-only (their rule for NaN is not the processor's max). Written out
# as the rule CasADi's own evaluation follows (NaN only when both are NaN; a tie gives x), they
# compile to a few instructions instead of a call that spills every live register (8 % of the
# crowd FMU's step at N = 64 went to those calls), and the C then also agrees with CasADi on
# ties of signed zeros, where glibc's fmax gives y (a test checks every case).
_LIBM_MIN_MAX = {"return fmax(x, y);": "return x >= y || y != y ? x : y;",
                 "return fmin(x, y);": "return x <= y || y != y ? x : y;"}


def _inline_min_max(code: str) -> str:
    """The bundle's C with casadi_fmax / casadi_fmin written out (see _LIBM_MIN_MAX)."""
    for call, rule in _LIBM_MIN_MAX.items():
        code = code.replace(call, rule)
    return code


def banner_comment(banner: str) -> str:
    """Return `banner` as a C block comment, one ` * ` line per banner line."""
    if "*/" in banner:
        raise CodegenError("the banner must not contain '*/' (it would end the C comment)")
    lines = banner.strip().splitlines() or [""]
    body = "".join(f" * {line}".rstrip() + "\n" for line in lines)
    return f"/*\n{body} */\n"


def _check_name(name: str) -> None:
    """Reject a bundle name that is not a C identifier: it prefixes every internal C symbol."""
    if not _IDENTIFIER.match(name):
        raise CodegenError(f"bundle name {name!r} is not a C identifier ([A-Za-z_][A-Za-z0-9_]*)")


def _check_self_contained(code: str, name: str) -> None:
    """Raise if CasADi replaced a part it cannot generate by an `#error` line."""
    errors = sorted({line.strip() for line in code.splitlines() if line.lstrip().startswith("#error")})
    if errors:
        raise CodegenError(
            f"bundle {name}: CasADi cannot generate self-contained C for: "
            + "; ".join(line.removeprefix("#error").strip() for line in errors)
            + f". Use a self-contained linear solver: {ALLOWED_SOLVERS}."
        )
