"""Reading and pooling finished native shear runs for the Bagnold scripts
(`pool-bagnold.py`, `bagnold-ladder.py`): one reader, one error, one pooling rule."""
import json
import math

# what defines the sheared state besides the seed and the shear rate
STATE = ("particles", "solid_fraction", "friction", "restitution", "contact_model", "strain",
         "transient_strain")


class NotARun(Exception):
    """A directory that holds no readable shear summary."""


def read_summary(path):
    """`path/summary.json` of a finished native shear run, or NotARun naming the file, the
    key and the fix (a missing file is the usual case: the run did not finish, or the
    directory is the case's, not its backend's `native-dem/`)."""
    file = f"{path.rstrip('/')}/summary.json"
    try:
        with open(file) as f:
            s = json.load(f)
    except FileNotFoundError:
        raise NotARun(f"{file}: no such file (give a run's backend directory, e.g. runs/<case>/native-dem, of a finished run)")
    except (OSError, ValueError) as e:
        raise NotARun(f"{file}: not a readable JSON summary ({e})")
    if not isinstance(s, dict) or s.get("scene") != "shear":
        raise NotARun(f"{file}: not a shear-scene summary (give `silo-verify run <shear case> --backend native-dem` results)")
    keys = STATE + ("averages", "bagnold_shear_stress", "k_star", "steps", "shear_rate")
    missing = [k for k in keys if k not in s]
    missing += [f"averages.{k}" for k in ("shear_stress", "coordination")
                if k not in s.get("averages", {})]
    if missing:
        raise NotARun(f"{file}: lacks {', '.join(missing)} (give `silo-verify run <shear case> --backend native-dem` results)")
    return s


def bagnold(s):
    """Bagnold's B = sigma_xy / (rho_s d^2 gamma_dot^2) of a summary and its standard error
    (the relative one of the block-averaged shear stress)."""
    tau = s["averages"]["shear_stress"]
    b = s["bagnold_shear_stress"]
    return b, b * tau["stderr"] / tau["value"]


def run_record(path):
    """What the Bagnold scripts take from a run: its path, k*, B and standard error, steps,
    coordination Z, whether its samples average their interval (`shear.sub_sample_every`:
    the same state, a smaller error) and the tuple of its state (STATE) for the replica
    checks."""
    s = read_summary(path)
    b, se = bagnold(s)
    return {
        "path": path,
        "k_star": s["k_star"],
        "shear_rate": s["shear_rate"],
        "b": b,
        "se": se,
        "steps": s["steps"],
        "z": s["averages"]["coordination"]["value"],
        "sub": "sub-samples" in s.get("steady_state_rule", ""),
        "state": tuple(s[k] for k in STATE),
    }


def pool(runs):
    """The inverse-variance mean of the runs' B and its standard error."""
    w = [1.0 / r["se"] ** 2 for r in runs]
    mean = sum(wi * r["b"] for wi, r in zip(w, runs)) / sum(w)
    return mean, math.sqrt(1.0 / sum(w))


def scatter(runs, mean):
    """The replicas' own check of their block-averaged errors: chi^2 per degree of freedom
    of the runs about the pooled mean (near 1 when the errors are right), and the standard
    error of the plain mean from the scatter between runs, std / sqrt(n)."""
    n = len(runs)
    chi2 = sum(((r["b"] - mean) / r["se"]) ** 2 for r in runs) / (n - 1)
    plain = sum(r["b"] for r in runs) / n
    std = math.sqrt(sum((r["b"] - plain) ** 2 for r in runs) / (n - 1))
    return chi2, std / math.sqrt(n)
