"""Make ``resolver.scene.<module>`` importable while ``resolver/scene.py`` still exists.

Until the package's scene layer becomes the folder ``resolver/scene/``, the plain module
``resolver/scene.py`` shadows that folder; giving the module a ``__path__`` lets the new
standalone modules in the folder be imported by their final names. A no-op once the folder is a
package.
"""

from __future__ import annotations

import os

import resolver.scene as _scene

if not hasattr(_scene, "__path__"):
    _scene.__path__ = [os.path.join(os.path.dirname(_scene.__file__), "scene")]
