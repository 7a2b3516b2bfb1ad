"""codegen: every design as a self-contained C99 module (one generator per kind, ``*_c.py``
beside its kind in the family's folder), compiled and driven from Python for verification.

Shared C writing in :mod:`~recoilctl.design.codegen.cwrite`; compilation, the ctypes
:class:`CompiledController` and the replay harness in :mod:`~recoilctl.design.codegen.c_harness`;
the registry's generators reached by :func:`generate_code` and :func:`code_from_table`.
"""

from recoilctl.design.codegen.c_harness import (STRICT_FLAGS, CompiledController, Library,
                                                ShadowedController, compile_object, compile_shared,
                                                replay_source, run_sanitized, static_memory,
                                                trigger_time)
from recoilctl.design.codegen.cwrite import PRECISIONS, CodegenError, GeneratedCode
from recoilctl.design.codegen.generate import code_from_table, generate_code

__all__ = ["PRECISIONS", "STRICT_FLAGS", "CodegenError", "CompiledController", "GeneratedCode",
           "Library", "ShadowedController", "code_from_table", "compile_object", "compile_shared",
           "generate_code",
           "replay_source", "run_sanitized", "static_memory", "trigger_time"]
