"""An independent Umeyama (1991) similarity in numpy, for tests/registration_umeyama.rs.
Reads JSON from stdin: a list of cases {"source": [[x, y, z], ...], "destination": [...]};
writes a list of {"scale": s, "rotation": 3x3 rows, "translation": [x, y, z]}."""
import json
import sys

import numpy as np


def umeyama(source: np.ndarray, destination: np.ndarray) -> dict:
    mu_s, mu_d = source.mean(axis=0), destination.mean(axis=0)
    s_c, d_c = source - mu_s, destination - mu_d
    covariance = d_c.T @ s_c / len(source)
    u, singular, vt = np.linalg.svd(covariance)
    sign = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[2, 2] = -1.0
    rotation = u @ sign @ vt
    variance = (s_c**2).sum() / len(source)
    scale = np.trace(np.diag(singular) @ sign) / variance
    translation = mu_d - scale * rotation @ mu_s
    return {
        "scale": float(scale),
        "rotation": rotation.tolist(),
        "translation": translation.tolist(),
    }


def main() -> None:
    cases = json.load(sys.stdin)
    answers = [
        umeyama(np.array(c["source"], dtype=float), np.array(c["destination"], dtype=float))
        for c in cases
    ]
    json.dump(answers, sys.stdout)


if __name__ == "__main__":
    main()
