"""What a Coulomb continuum does with the blocks of ``snowmps validate sliding-block``: the
depth-averaged model of Savage & Hutter (1989) in 1D, as the reference the validation's
criteria can be read against (issue 22; docs/rheology.md, "Stick and slip at the bed").

On a plane inclined by theta, in the slope's frame (x down the slope),

    h_t + (h u)_x = 0,
    (h u)_t + (h u^2 + K g cos(theta) h^2 / 2)_x = h g sin(theta) - sgn(u) h g cos(theta) tan(delta),

with the earth-pressure coefficient K of Savage & Hutter, K = 2 sec^2(phi) (1 -+ (1 -
cos^2(phi) sec^2(delta))^(1/2)) - 1, which is 2 sec^2(phi) - 1 for delta = phi (1.396 at
24 deg), or the hydrostatic K = 1. Finite volumes (Rusanov fluxes, first order), the friction
as a block's return mapping per cell (a cell whose momentum the step's friction impulse can
cancel stops), a dry cell below 1e-9 m. The block of the validation: a rectangle of
``layers`` l0 thick and 30 l0 long, at rest, l0 = 1 cm.

Reported per block: the largest kinetic energy from 1 s on over its peak (the rest criterion
< 0.001), when the kinetic energy last exceeds 0.1 % of its peak, the final length of the
deposit; for the slides (theta = phi + 10 deg) the centre of mass's acceleration and the
share of the mass displaced from the centre of mass's motion by more than 5 l0 at 0.6 s
(the criterion <= 2 %), from the mass coordinates.

    python validation/savage_hutter_block.py [--k hydrostatic] [--cells-per-l0 10]
"""

from __future__ import annotations

import argparse

import numpy as np

G = 9.81
L0 = 0.01
PHI = 24.0
DRY = 1e-9


def earth_pressure(phi_deg: float, delta_deg: float, hydrostatic: bool) -> float:
    """K of Savage & Hutter (1989); the active value (the spreading's), 1 if ``hydrostatic``."""
    if hydrostatic:
        return 1.0
    phi, delta = np.radians(phi_deg), np.radians(delta_deg)
    root = np.sqrt(max(1.0 - np.cos(phi) ** 2 / np.cos(delta) ** 2, 0.0))
    return 2.0 / np.cos(phi) ** 2 * (1.0 - root) - 1.0


def run(layers: int, slope_deg: float, end_time: float, k: float, cells_per_l0: int = 10,
        delta_deg: float = PHI):
    theta, tan_delta = np.radians(slope_deg), np.tan(np.radians(delta_deg))
    dx = L0 / cells_per_l0
    length = 30 * L0
    x_max = length + 0.5 * G * np.sin(theta) * end_time ** 2 + 1.0
    x = np.arange(-1.0, x_max, dx) + 0.5 * dx
    h = np.where((x > 0) & (x < length), layers * L0, 0.0)
    m = np.zeros_like(h)
    beta = k * G * np.cos(theta)
    t, out = 0.0, dict(t=[], ke=[], com=[], h=None, x=x)
    mass0 = h.sum() * dx
    # mass coordinates (0..1) followed through the run: a marker's position is where the
    # cumulative mass reaches its share
    shares = (np.arange(2000) + 0.5) / 2000

    def markers(hh):
        cum = np.concatenate([[0.0], np.cumsum(hh) * dx]) / max(hh.sum() * dx, 1e-300)
        edges = np.concatenate([x - 0.5 * dx, [x[-1] + 0.5 * dx]])
        return np.interp(shares, cum, edges)

    start = markers(h)
    while t < end_time - 1e-12:
        wet = h > DRY
        u = np.where(wet, m / np.maximum(h, DRY), 0.0)
        c = np.sqrt(beta * np.maximum(h, 0.0))
        speed = float((np.abs(u) + c).max())
        dt = min(0.4 * dx / max(speed, 1e-6), end_time - t, 1e-3)
        # Rusanov flux at the faces i+1/2
        f_h = m
        f_m = m * u + 0.5 * beta * h * h
        a = np.maximum((np.abs(u) + c)[:-1], (np.abs(u) + c)[1:])
        flux_h = 0.5 * (f_h[:-1] + f_h[1:]) - 0.5 * a * (h[1:] - h[:-1])
        flux_m = 0.5 * (f_m[:-1] + f_m[1:]) - 0.5 * a * (m[1:] - m[:-1])
        h_new = h.copy()
        m_new = m.copy()
        h_new[1:-1] -= dt / dx * (flux_h[1:] - flux_h[:-1])
        m_new[1:-1] -= dt / dx * (flux_m[1:] - flux_m[:-1])
        h_new = np.maximum(h_new, 0.0)
        m_new += dt * h_new * G * np.sin(theta)
        # Coulomb friction: a block's return mapping per cell
        impulse = dt * h_new * G * np.cos(theta) * tan_delta
        m_new = np.where(np.abs(m_new) <= impulse, 0.0, m_new - np.sign(m_new) * impulse)
        m_new[h_new <= DRY] = 0.0
        h, m, t = h_new, m_new, t + dt
        u = np.where(h > DRY, m / np.maximum(h, DRY), 0.0)
        out["t"].append(t)
        out["ke"].append(float(0.5 * (h * u * u).sum() * dx))
        out["com"].append(float((h * x).sum() * dx / max(h.sum() * dx, 1e-300)))
    out = {key: (np.array(v) if isinstance(v, list) else v) for key, v in out.items()}
    out["h"] = h
    out["mass_error"] = abs(h.sum() * dx - mass0) / mass0
    shift = markers(h) - start
    out["off_body"] = float(np.mean(np.abs(shift - shift.mean()) > 5 * L0))
    wet = np.flatnonzero(h > 1e-4 * layers * L0)
    out["deposit_length_l0"] = float((x[wet[-1]] - x[wet[0]] + dx) / L0) if len(wet) else 0.0
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", choices=("savage-hutter", "hydrostatic"), default="savage-hutter")
    ap.add_argument("--cells-per-l0", type=int, default=10)
    args = ap.parse_args(argv)
    k = earth_pressure(PHI, PHI, args.k == "hydrostatic")
    print(f"K = {k:.3f} ({args.k}), phi = delta = {PHI} deg, l0 = {L0} m, "
          f"{args.cells_per_l0} cells per l0")
    print("rest on phi - 4 deg (1.5 s): layers, late KE / peak (from 1 s), last time KE > 0.1 % "
          "of peak, centre of mass moved (m), deposit length (l0)")
    for n in (1, 2, 3, 5, 10):
        r = run(n, PHI - 4.0, 1.5, k, args.cells_per_l0)
        late = r["t"] >= 1.0
        ratio = r["ke"][late].max() / r["ke"].max()
        above = r["t"][r["ke"] > 1e-3 * r["ke"].max()]
        print(f"  {n:2d}  {ratio:.3g}  {above[-1]:.2f} s  {r['com'][-1] - r['com'][0]:.3f} m"
              f"  {r['deposit_length_l0']:.0f}"
              f"  (mass error {r['mass_error']:.1e})")
    theta = np.radians(PHI + 10.0)
    expected = G * (np.sin(theta) - np.cos(theta) * np.tan(np.radians(PHI)))
    print(f"slides on phi + 10 deg (0.6 s; expected {expected:.4f} m/s^2): layers, "
          "acceleration of the centre of mass from 0.1 s, share more than 5 l0 off the body")
    for n in (5, 10):
        r = run(n, PHI + 10.0, 0.6, k, args.cells_per_l0)
        use = r["t"] >= 0.1
        a = 2.0 * np.polyfit(r["t"][use], r["com"][use], 2)[0]
        print(f"  {n:2d}  {a:.4f} m/s^2 ({a / expected - 1:+.2%})  {r['off_body']:.1%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
