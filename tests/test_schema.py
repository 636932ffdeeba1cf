"""One config schema: every place that lists the engine's parameters agrees with
``_core.CONFIG_SCHEMA`` (dem-core's ``config::FIELDS``, the one source).

Each test fails when one place drifts: a field added to, removed from or
renamed in only the engine, the bindings, the type stubs, ``ShearConfig`` or
the ``jamrheo run`` command line.  (The Rust side is held to the table by
``crates/dem-core/tests/schema.rs`` and the exhaustive destructuring in
``SimConfig::values`` and the checkpoint writer.)
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
from pathlib import Path
from typing import Any

import pytest

from jamrheo import ShearConfig, _core
from jamrheo.cli import build_parser
from jamrheo.cli import run as cli_run
from jamrheo.config import DEFAULT_RESTITUTION, ENGINE_NAMES

SCHEMA: list[dict[str, Any]] = _core.CONFIG_SCHEMA
NAMES = [f["name"] for f in SCHEMA]
DEFAULTS = {f["name"]: f["default"] for f in SCHEMA}
KINDS = {f["name"]: f["kind"] for f in SCHEMA}
#: Engine keyword -> ShearConfig field.
FIELD_NAMES = {v: k for k, v in ENGINE_NAMES.items()}
STUB = Path(_core.__file__).with_name("_core.pyi")
if not STUB.exists():  # an installed wheel next to a source checkout
    STUB = Path(__file__).resolve().parents[1] / "python" / "jamrheo" / "_core.pyi"

#: The stub annotation each kind is written with (``contact`` is a Literal).
STUB_TYPES = {
    "int": "int",
    "float": "float",
    "bool": "bool",
    "str": "Literal['hooke', 'hertz']",
    "optional float": "float | None",
}
PY_TYPES = {"int": int, "float": float, "bool": bool, "str": str}


def test_schema_is_well_formed() -> None:
    assert len(NAMES) == len(set(NAMES)), "a name listed twice"
    for f in SCHEMA:
        assert set(f) == {"name", "kind", "default", "doc"}
        assert f["kind"] in STUB_TYPES, f
        assert f["doc"] and "\n" not in f["doc"], f
        d = f["default"]
        if f["kind"] == "optional float":
            assert d is None or type(d) is float, f
        else:
            assert type(d) is PY_TYPES[f["kind"]], f


def test_config_keys_are_the_schema() -> None:
    assert _core.CONFIG_KEYS == NAMES


def test_default_config_is_the_schema_defaults() -> None:
    got = _core.default_config()
    assert list(got) == NAMES
    assert got == DEFAULTS
    for name, v in got.items():
        assert type(v) is type(DEFAULTS[name]), name


def test_config_round_trips_every_field() -> None:
    """``Simulation(**kw).config`` hands back every keyword (from_kwargs and to_dict agree)."""
    kw = dict(
        n=300,
        phi=0.5,
        polydispersity=0.1,
        diameter=1.0,
        density=1.5,
        contact="hertz",
        kn=2.0,
        kt_over_kn=0.5,
        restitution=None,
        gamma_n=0.3,
        gamma_t=0.1,
        mu=0.25,
        shear_rate=2e-3,
        dt_over_tc=0.03,
        skin=0.2,
        hertz_ref_overlap=0.02,
        sample_interval=7,
        max_overlap=0.4,
        seed=5,
        threads=2,
        clamp_normal_force=True,
    )
    assert list(kw) == NAMES  # extend kw when the schema grows
    assert _core.Simulation(**kw).config == kw


def _shear_fields() -> list[dataclasses.Field[Any]]:
    return [f for f in dataclasses.fields(ShearConfig) if f.init]


def test_shear_config_fields_are_the_schema() -> None:
    # ShearConfig keeps the paper's field order and names (rate, e); compare through ENGINE_NAMES.
    engine = [ENGINE_NAMES.get(f.name, f.name) for f in _shear_fields()]
    assert len(engine) == len(set(engine))
    assert sorted(engine) == sorted(NAMES)
    assert set(ENGINE_NAMES.values()) <= set(NAMES)


def test_shear_config_defaults_are_the_schema() -> None:
    # Documented exceptions:
    # - e (restitution): the field defaults to None so that giving gamma_n alone
    #   works; with neither given, __post_init__ sets DEFAULT_RESTITUTION, which
    #   must be the engine's default (checked below on ShearConfig()).
    # - sample_interval: None means "auto" (about 200 samples per unit strain,
    #   chosen by jamrheo.shear), not the engine's fixed default.
    exceptions = {"restitution": None, "sample_interval": None}
    for f in _shear_fields():
        name = ENGINE_NAMES.get(f.name, f.name)
        want = exceptions.get(name, DEFAULTS[name])
        assert f.default == want, f"ShearConfig.{f.name} defaults to {f.default!r}, schema {DEFAULTS[name]!r}"
        assert type(f.default) is type(want), f.name
    assert DEFAULT_RESTITUTION == DEFAULTS["restitution"]
    assert ShearConfig().e == DEFAULTS["restitution"]
    assert ShearConfig().engine_kwargs().keys() == set(NAMES)


def _stub() -> ast.Module:
    return ast.parse(STUB.read_text(encoding="utf-8"))


def _class(tree: ast.Module, name: str) -> ast.ClassDef:
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name == name:
            return node
    raise AssertionError(f"no class {name} in {STUB}")


def test_stub_engine_config_is_the_schema() -> None:
    cls = _class(_stub(), "EngineConfig")
    fields = {
        node.target.id: ast.unparse(node.annotation)
        for node in cls.body
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
    }
    assert list(fields) == NAMES
    assert fields == {n: STUB_TYPES[KINDS[n]] for n in NAMES}


def test_stub_simulation_init_is_the_schema() -> None:
    cls = _class(_stub(), "Simulation")
    init = next(n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == "__init__")
    assert [a.arg for a in init.args.args] == ["self"]
    kw = {a.arg: ast.unparse(a.annotation) for a in init.args.kwonlyargs if a.annotation is not None}
    assert [a.arg for a in init.args.kwonlyargs] == NAMES
    assert kw == {n: STUB_TYPES[KINDS[n]] for n in NAMES}


def _run_parser() -> argparse.ArgumentParser:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["run"]


def test_cli_run_has_a_flag_for_every_field() -> None:
    dests = {a.dest for a in _run_parser()._actions}
    fields = {FIELD_NAMES.get(n, n) for n in NAMES}
    # Deliberately without a flag (they fix the units); see cli/run.py.
    not_exposed = set(cli_run.NOT_EXPOSED)
    assert not_exposed <= fields
    missing = fields - not_exposed - dests
    assert not missing, f"jamrheo run has no flag for {sorted(missing)}"
    assert not (not_exposed & dests), "a field listed as not exposed has a flag"
    assert len(cli_run._CONFIG_ARGS) == len(set(cli_run._CONFIG_ARGS))
    assert set(cli_run._CONFIG_ARGS) == fields - not_exposed


@pytest.mark.parametrize("name", sorted(set(cli_run._CONFIG_ARGS)))
def test_cli_flag_reaches_shear_config(name: str) -> None:
    """Each flag parses to its field with the field's type."""
    parser = _run_parser()
    action = next(a for a in parser._actions if a.dest == name)
    flag = action.option_strings[0]
    kind = KINDS[ENGINE_NAMES.get(name, name)]
    if kind == "bool":
        args = parser.parse_args([flag])
        assert getattr(args, name) is True
        assert getattr(parser.parse_args([]), name) is None
        return
    value = {"int": "3", "str": "hertz"}.get(kind, "0.25")
    args = parser.parse_args([flag, value])
    assert type(getattr(args, name)) is PY_TYPES.get(kind, float)
    assert getattr(parser.parse_args([]), name) is None
