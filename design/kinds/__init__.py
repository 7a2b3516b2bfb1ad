"""kinds: one module per design kind, each declaring its :class:`~recoilctl.design.kind.DesignKind`.

The registry (:mod:`recoilctl.design.registry`) lists them; nothing else names a kind.
"""
