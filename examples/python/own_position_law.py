"""Your own position law in place of the paper's (9), keeping the attitude commands (14),
the thrust (13), the TD (21), the torque law (22) and the mixer.

The law here is the paper's PD law plus an integral term: with a 20 % mass error in the
controller's model, the paper's law settles below the reference (it has no integral), and
this one does not.

    python examples/python/own_position_law.py
"""

import numpy as np

import zuo_quad

H = 0.01  # s, the paper's sampling time


class PdiLaw:
    """U = p_c'' + K1 (v_c - v) + K2 (p_c - p) + Ki integral(p_c - p), m/s^2, ENU."""

    def __init__(self, k1=2.0, k2=1.0, ki=0.5):
        self.k1, self.k2, self.ki = k1, k2, ki
        self.integral = np.zeros(3)

    def __call__(self, reference, state):
        e = reference["position"] - state[0:3]
        self.integral += e * H
        return reference["acceleration"] + self.k1 * (reference["velocity"] - state[3:6]) + self.k2 * e + self.ki * self.integral


def fly(controller, seconds=30.0):
    # The plant is Table 1; the controller's model (below) is 20 % light.
    plant = zuo_quad.Plant("table1")
    plant.reset(rotor_speeds=[plant.hover_rotor_speed] * 4)
    hold = {"position": [0.0, 0.0, 1.0]}
    out = plant.run(controller, seconds, 1e-3, reference=hold)
    return out["state"][-1, 2]


def main():
    light = "table1-light.toml"
    # A model airframe 20 % lighter than the plant: Table 1 with another mass.
    import pathlib, re, tomllib  # noqa: E401 (kept beside its one use)

    table1 = pathlib.Path(__file__).resolve().parents[2] / "plant" / "airframes" / "zuo-table1.toml"
    text = re.sub(r"(?m)^mass = [0-9.]+", f"mass = {0.8 * tomllib.loads(table1.read_text())['mass']}", table1.read_text())
    pathlib.Path(light).write_text(text)
    try:
        paper = zuo_quad.Controller(airframe=light)
        own = zuo_quad.Controller(airframe=light, position_law=PdiLaw())
        z_paper, z_own = fly(paper), fly(own)
    finally:
        pathlib.Path(light).unlink()
    print(f"holding z = 1 m with a 20 % light model: paper's law (9) z = {z_paper:.3f} m, with an integral z = {z_own:.3f} m")


if __name__ == "__main__":
    main()
