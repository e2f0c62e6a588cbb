"""Registries of classes by name: hydrodynamic models, evaluators, objectives, solvers.

A concept that users extend by subclassing (a new model, evaluator, descent rule) keeps a
dictionary `name -> class`; a subclass that sets a string `name` in its own body is
registered when it is defined, so the string aliases of the API and the command line find
it. The one rule, here once.
"""

from __future__ import annotations


def register(registry: dict, cls: type, what: str) -> None:
    """Register `cls` under the `name` it defines (if it defines one) in `registry`;
    refuse a second, different class of the same name. `what` names the concept in the
    message ("a hydrodynamic model")."""
    name = cls.__dict__.get("name")
    if not isinstance(name, str):
        return
    if name in registry and registry[name].__qualname__ != cls.__qualname__:
        raise ValueError(f"{what} named {name!r} exists already ({registry[name]})")
    registry[name] = cls


def instance(registry: dict, value, base: type, what: str, public: str):
    """An instance of `base` from an instance, a subclass or a registered name; else a
    `ValueError` naming the choices (`what`: "hydrodynamic model"; `public`: the class as
    users spell it, "trijax.HydroModel")."""
    if isinstance(value, base):
        return value
    if isinstance(value, type) and issubclass(value, base):
        return value()
    if isinstance(value, str) and value in registry:
        return registry[value]()
    raise ValueError(f"unknown {what} {value!r}; choose one of {tuple(registry)} or pass a {public}")
