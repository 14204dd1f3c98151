"""Stand-in for shap: crmonitor.mpr.learning.model_evaluator imports the module and uses it only
in a branch that is switched off (`run_shap = False`) (see README.md)."""


def __getattr__(name):
    raise RuntimeError(f"shap stand-in: shap.{name} is not available")
