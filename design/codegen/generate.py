"""A design's C module by its kind's generator (:attr:`DesignKind.codegen`), from a controller
or from an exported gain table (rebuilt first, :func:`recoilctl.design.rebuild.rebuild`)."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.design.codegen.cwrite import CodegenError, GeneratedCode, c_identifier
from recoilctl.design.controller import Controller
from recoilctl.design.gains import GainTable
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint


def generate_code(controller: Controller, model: PlantModel, *, name: str,
                  study_params: Mapping[str, Any], prefix: str | None = None,
                  precision: str = "float64") -> GeneratedCode:
    """The C module of ``controller`` by its kind's generator.

    Parameters
    ----------
    controller : Controller
        The design.
    model : PlantModel
        The plant it was designed for.
    name : str
        File stem of ``<name>.h`` / ``<name>.c``.
    study_params : Mapping
        The study's parameters, for the header's comment.
    prefix : str, optional
        C identifier prefix; default ``name`` as a C identifier.
    precision : str
        ``"float64"`` (default) or ``"float32"``.

    Raises
    ------
    CodegenError
        When the kind has no generator, or the generator refuses the design.
    """
    from recoilctl.design.registry import UnknownKindError, kind  # the kinds import this package

    try:
        generator = kind(controller.kind).codegen
    except UnknownKindError as err:
        raise CodegenError(f"no C generator: {err}") from None
    if generator is None:
        raise CodegenError(f"the {controller.kind!r} kind has no C generator")
    return generator(controller, model, name=name, study_params=study_params,
                     prefix=prefix if prefix is not None else c_identifier(name),
                     precision=precision)


def code_from_table(table: GainTable, model: PlantModel, op: OperatingPoint | None, *,
                    name: str, study_params: Mapping[str, Any], prefix: str | None = None,
                    precision: str = "float64") -> GeneratedCode | None:
    """The C module of the design an exported ``table`` describes, or None when its kind has
    no generator.

    Raises
    ------
    CodegenError
        When the table cannot be rebuilt or the generator refuses the design.
    """
    from recoilctl.design.gains import ExportError
    from recoilctl.design.rebuild import rebuild
    from recoilctl.design.registry import UnknownKindError, kind

    try:
        if kind(table.kind).codegen is None:
            return None
    except UnknownKindError:
        return None
    try:
        controller = rebuild(table, model, op, study_params=study_params)
    except ExportError as err:
        raise CodegenError(f"cannot rebuild the design for its C code: {err}") from None
    return generate_code(controller, model, name=name, study_params=study_params,
                         prefix=prefix, precision=precision)
