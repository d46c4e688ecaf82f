"""Store keys of user callables: a changed callable never gets the old callable's numbers."""

from __future__ import annotations

import functools
import textwrap

from foldq import uq


def _load(tmp_path, body: str):
    """Define ``f`` from source in a fresh module file (as a user's script would)."""
    import importlib.util

    path = tmp_path / "user_model.py"
    path.write_text(textwrap.dedent(body))
    spec = importlib.util.spec_from_file_location("user_model", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.f


def test_changed_callable_is_recomputed_not_read_from_store(tmp_path):
    store = uq.SQLiteStore(tmp_path / "runs.sqlite")
    pts = [{"x": 1.0}, {"x": 2.0}]
    f1 = _load(tmp_path, "def f(x):\n    return x\n")
    ev1 = uq.evaluate(f1, pts, executor="serial", store=store, progress=False)
    assert list(ev1.outputs) == [1.0, 2.0]
    # same name, same module, new body (the README's x -> 100 x)
    f2 = _load(tmp_path, "def f(x):\n    return 100 * x\n")
    ev2 = uq.evaluate(f2, pts, executor="serial", store=store, progress=False)
    assert list(ev2.outputs) == [100.0, 200.0]
    assert ev1.model_id != ev2.model_id
    assert ev1.model_id.startswith("user_model.f#")
    # the unchanged callable is still served from the store
    again = _load(tmp_path, "def f(x):\n    return x\n")
    assert uq.default_model_id(again) == ev1.model_id


def test_partial_and_closure_values_enter_the_hash():
    def scale(x, k):
        return k * x

    assert uq.default_model_id(functools.partial(scale, k=1)) != \
        uq.default_model_id(functools.partial(scale, k=100))

    def make(k):
        def g(x):
            return k * x
        return g

    assert uq.default_model_id(make(1)) != uq.default_model_id(make(100))
    assert uq.default_model_id(make(1)) == uq.default_model_id(make(1))


def test_explicit_model_id_wins():
    def f(x):
        return x

    f.model_id = "mine@2"
    assert uq.default_model_id(f) == "mine@2"
