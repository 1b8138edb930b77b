"""Controllers for the bipedenv robots and the BTSLIP template.

Installed as ``bipedenv.controllers``. Nothing in this package imports gymnasium: the controllers
take a MuJoCo model and data (or, for the template, plain numpy state) and return torques.
"""
