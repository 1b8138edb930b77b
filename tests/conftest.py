"""Shared test setup.

bipedenv is imported before any test module imports mujoco: the package sets the headless
rendering default (``MUJOCO_GL``, ``bipedenv/__init__.py``) and mujoco picks its GL backend when
it is first imported, so a test module that imports mujoco first (collected before the
rendering tests) would leave them without a GL context.
"""

import bipedenv  # noqa: F401
