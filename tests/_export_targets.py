"""Shared export targets of the export tests: the FO-PID of FOMCON's G2 as tune --plant
writes it (tuned.toml), with fixed gains from a tuning run (ITAE, PM >= 35 deg)."""

from __future__ import annotations

from pathlib import Path

G2 = "1/(0.8s^2.2+0.5s^0.9+1)"
#: a tune --plant result for G2 (omega_f = 100 rad/s): gain crossover 23.6 rad/s, PM 35.6 deg
G2_FOPID = {"form": "fopid", "kp": 20.38, "ki": 65.18, "lambda": 1.14, "kd": 78.85,
            "mu": 0.75, "omega_f": 100.0}


#: a tune --plant result for G2 under ``--constraint "pm>=45"`` (omega_f = 100 rad/s)
G2_FOPID_PM45 = {"form": "fopid", "kp": 85.98, "ki": 1.23, "lambda": 1.07, "kd": 33.26,
                 "mu": 1.28, "omega_f": 100.0}


def write_g2(directory: Path, *, controller: bool = True, gains: dict | None = None) -> Path:
    """``directory/tuned.toml`` of the G2 FO-PID (or of the bare plant); returns the dir."""
    from fracctl.lti import LTIPlant

    directory.mkdir(parents=True, exist_ok=True)
    LTIPlant(G2, gains or G2_FOPID, name="g2").write(directory / "tuned.toml")
    if not controller:
        text = (directory / "tuned.toml").read_text()
        head, _, tail = text.partition("[controller]")
        (directory / "tuned.toml").write_text(head + "[evaluation]" +
                                              tail.partition("[evaluation]")[2])
    return directory
