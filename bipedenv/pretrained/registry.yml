# Pretrained models shipped with bipedenv: `bipedenv pretrained [--json]` lists them,
# `bipedenv eval --policy pretrained:NAME` evaluates one, and
# `bipedenv.policies.load_pretrained(NAME)` loads one in Python.
# An entry, keyed by its name:
#   env_id:      the env id it was trained on
#   env_kwargs:  its env kwargs (action mode, terrain, pushes, terrain scan, ...)
#   algo:        ppo or sac
#   mode:        the action mode (residual, torque, command)
#   path:        folder, relative to this file, holding model.zip (and vecnormalize.pkl when the
#                run normalised observations)
#   description: one line: what it was trained for, budget and held-out result
# BIPEDENV_PRETRAINED=/path/to/registry.yml uses another registry (its paths relative to it).
models: {}
