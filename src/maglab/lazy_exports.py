"""Package namespaces whose names are imported on first use (PEP 562), so that importing one submodule (say
``maglab.lti.batch`` for ``maglab tune``) does not import every sibling and their heavy dependencies."""

import importlib
import sys
import types


class _LazyPackage(types.ModuleType):
    """A package whose exported names win over its submodules of the same name (``maglab.lti.zpk`` the function,
    ``maglab.design.pd`` the designer), as when the package imported them eagerly: the import system's binding of
    a loaded submodule to such a name is not kept."""

    def __setattr__(self, name, value):
        if isinstance(value, types.ModuleType) and name in self.__dict__.get("_EXPORTED", ()):
            return
        super().__setattr__(name, value)


def lazy_namespace(package, sources):
    """``(__getattr__, __dir__, __all__)`` for ``package`` (its ``__name__``) exporting ``sources``: submodule name ->
    the names it provides. A name is imported from its submodule when first read, then kept in the package."""
    where = {name: f"{package}.{module}" for module, names in sources.items() for name in names}
    module = sys.modules[package]
    module._EXPORTED = frozenset(where)
    module.__class__ = _LazyPackage

    def __getattr__(name):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(where[name]), name)
        setattr(module, name, value)
        return value

    def __dir__():
        return sorted(set(vars(module)) | set(where))

    return __getattr__, __dir__, sorted(where)
