"""recoilctl: control design for multirotors that carry a projectile-launching device.

The pipeline lives in the stage subpackages ``recoilctl.ocp`` -> ``recoilctl.linearize`` ->
``recoilctl.design`` -> ``recoilctl.validate``; this package holds the CLI and the study loader.
"""

__version__ = "0.1.0"
