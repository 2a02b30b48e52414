#!/usr/bin/env python3
"""Write falco_fsw/gnc/ekf_generated.py: the flight EKF's predict and update as plain floats.

    python3 tools/gen_ekf.py            # rewrite the module
    python3 tools/gen_ekf.py --check    # exit 1 when the committed module is stale

Development time only: sympy derives, the flight code never imports sympy (nor this file).
The model is gnc/estimator.py's, equation for equation (docs/estimator.md):

- state x = (φ, θ, ψ, φ̇, θ̇, ψ̇), eq. (11);
- prediction x ← F x + B u, F = [[I, T_F I], [0, I]], B u = [½T² a; T a] with
  a = W_η(q)⁻¹ J⁻¹ τ (the commanded Euler acceleration, eq. 21 inverted), and
  P ← F P Fᵀ + Q, Q = σ_a² G Gᵀ per axis, G = (T_F²/2, T_F) — exactly filterpy's
  ExtendedKalmanFilter.predict(u). T_F is the period F and Q were built for (the
  estimator rebuilds them only when the period moves, see AttitudeEKF._set_dt), T this
  period's: filterpy's x = F x + B u uses the same two;
- measurements (eq. 20-21): z = (φ, θ, ψ, ω) with h(x) = (q, W_η(q) q̇) and the
  Jacobian H = ∂h/∂x derived here by sympy from W_η itself, or the rates alone;
- residual y = z − h(x̄) with the roll and yaw parts wrapped to (−π, π].

Why the update is sequential: R is diagonal, so the batch update (K = P̄Hᵀ S⁻¹) equals
m scalar updates of the measurement model linearised once at the prior x̄ — the i-th
one with innovation y_i − H_i (x − x̄) — which needs no matrix inverse, and each costs
one division. P is symmetric and kept once (its 21 upper-triangle entries, row by
row); a scalar update is P ← P − (P Hᵢᵀ)(P Hᵢᵀ)ᵀ / sᵢ. Entries that sympy proves zero
(the angle rows of H are unit vectors, ∂h/∂ψ = 0) are left out of the code, not
multiplied by 0.0.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

import sympy as sp

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "falco_fsw" / "gnc" / "ekf_generated.py"

N = 6
X = sp.symbols("x0:6")
phi, theta = X[0], X[1]
sf, cf, st, ct = sp.symbols("sf cf st ct")
TRIG = {sp.sin(phi): sf, sp.cos(phi): cf, sp.sin(theta): st, sp.cos(theta): ct}
PIDX = [(i, j) for i in range(N) for j in range(i, N)]          # upper triangle, row by row
PSYM = {(i, j): sp.Symbol(f"p{i}{j}") for i, j in PIDX}


def p(i: int, j: int) -> sp.Symbol:
    return PSYM[(i, j) if i <= j else (j, i)]


def W_eta() -> sp.Matrix:
    """Eq. (21): ω = W_η(q) q̇."""
    return sp.Matrix([[1, 0, -sp.sin(theta)],
                      [0, sp.cos(phi), sp.sin(phi) * sp.cos(theta)],
                      [0, -sp.sin(phi), sp.cos(phi) * sp.cos(theta)]])


def code(e: sp.Expr) -> str:
    return sp.pycode(sp.expand(e).xreplace(TRIG) if not isinstance(e, sp.Symbol) else e,
                     fully_qualified_modules=False)


def trig_code(e: sp.Expr) -> str:
    return sp.pycode(sp.simplify(e).xreplace(TRIG), fully_qualified_modules=False)


def measurement_model() -> tuple[list[sp.Expr], list[list[sp.Expr]]]:
    """h(x) and H = ∂h/∂x for the six measurements (angles, then body rates)."""
    qdot = sp.Matrix(X[3:])
    h = list(X[:3]) + list(W_eta() * qdot)
    H = sp.Matrix(h).jacobian(sp.Matrix(X))
    return h, [[sp.simplify(H[i, j]) for j in range(N)] for i in range(N)]


def gen_accel() -> list[str]:
    Winv = sp.simplify(W_eta().inv())
    w = sp.symbols("w0:3")
    a = Winv * sp.Matrix(w)
    lines = ["def euler_accel(phi: float, theta: float, jinv: _Row9, tau: Sequence[float]) -> _Row3:",
             '    """a = W_η(q)⁻¹ J⁻¹ τ (eq. 21 inverted): the Euler acceleration the commanded',
             '    torque gives. Singular at cos θ = 0 (the caller guards)."""',
             "    j0, j1, j2, j3, j4, j5, j6, j7, j8 = jinv",
             "    t0, t1, t2 = tau[0], tau[1], tau[2]",
             "    w0 = j0 * t0 + j1 * t1 + j2 * t2      # J⁻¹ τ: body angular acceleration",
             "    w1 = j3 * t0 + j4 * t1 + j5 * t2",
             "    w2 = j6 * t0 + j7 * t1 + j8 * t2",
             "    sf, cf = _sin(phi), _cos(phi)",
             "    st, ct = _sin(theta), _cos(theta)"]
    subs = {X[0]: sp.Symbol("phi"), X[1]: sp.Symbol("theta")}
    outs = []
    for k in range(3):
        e = sp.simplify(a[k]).xreplace(TRIG).subs(subs)
        e = e.xreplace({sp.sin(sp.Symbol("phi")): sf, sp.cos(sp.Symbol("phi")): cf,
                        sp.sin(sp.Symbol("theta")): st, sp.cos(sp.Symbol("theta")): ct,
                        sp.tan(sp.Symbol("theta")): st / ct})
        outs.append(sp.pycode(sp.simplify(e), fully_qualified_modules=False))
    lines.append(f"    return ({outs[0]},\n            {outs[1]},\n            {outs[2]})")
    return lines


def gen_rates(h: list[sp.Expr]) -> list[str]:
    return ["def body_rates(x: Sequence[float]) -> _Row3:",
            '    """ω = W_η(q) q̇, eq. (20)-(21)."""',
            "    x0, x1, _x2, x3, x4, x5 = x",
            "    sf, cf, st, ct = _sin(x0), _cos(x0), _sin(x1), _cos(x1)",
            f"    return ({code(h[3])}, {code(h[4])}, {code(h[5])})"]


def gen_predict() -> list[str]:
    dtf, q11, q12, q22 = sp.symbols("dtf q11 q12 q22")
    I3, Z3 = sp.eye(3), sp.zeros(3)
    F = sp.Matrix(sp.BlockMatrix([[I3, dtf * I3], [Z3, I3]]))
    Qblk = sp.Matrix([[q11, q12], [q12, q22]])
    Q = sp.zeros(N)
    for ax in range(3):
        for r in range(2):
            for c in range(2):
                Q[ax + 3 * r, ax + 3 * c] = Qblk[r, c]
    Pm = sp.Matrix(N, N, lambda i, j: p(i, j))
    Pn = F * Pm * F.T + Q
    a = sp.symbols("a0:3")
    h2 = sp.Symbol("h2")
    Tdt = sp.Symbol("dt")
    xs = sp.Matrix(X)
    xn = F * xs + sp.Matrix([h2 * a[0], h2 * a[1], h2 * a[2], Tdt * a[0], Tdt * a[1], Tdt * a[2]])
    lines = ["def predict(x: Sequence[float], P: Sequence[float], a: Sequence[float], dt: float, dtf: float,",
             "            q11: float, q12: float, q22: float) -> tuple[_Row6, _Sym6]:",
             '    """x ← F x + [½T² a; T a], P ← F P Fᵀ + Q (filterpy\'s predict(u) with B u written',
             "    out); F, Q for the period dtf, q11 = σ²T_F⁴/4, q12 = σ²T_F³/2, q22 = σ²T_F²",
             '    (Q = σ_a² G Gᵀ per axis); dt the period this step covers."""',
             "    x0, x1, x2, x3, x4, x5 = x",
             "    " + ", ".join(str(PSYM[k]) for k in PIDX) + " = P",
             "    a0, a1, a2 = a[0], a[1], a[2]",
             "    h2 = 0.5 * dt * dt"]
    lines.append("    xn = (" + ",\n          ".join(code(xn[i]) for i in range(N)) + ")")
    d2 = sp.Symbol("d2")
    lines.append("    d2 = dtf * dtf")
    lines.append("    Pn = (" + ",\n          ".join(
        code(sp.expand(Pn[i, j]).subs(dtf ** 2, d2)) for i, j in PIDX) + ")")
    lines.append("    return xn, Pn")
    return lines


def gen_update(name: str, rows: list[int], h: list[sp.Expr], H: list[list[sp.Expr]]) -> list[str]:
    """Sequential scalar updates of the measurements `rows` (indices into h), linearised at x̄."""
    nz = {i: [j for j in range(N) if H[i][j] != 0] for i in rows}
    doc_rows = ", ".join({0: "φ", 1: "θ", 2: "ψ", 3: "ω_x", 4: "ω_y", 5: "ω_z"}[i] for i in rows)
    rargs = "r_angle: float, r_rate: float" if any(i < 3 for i in rows) else "r_rate: float"
    lines = [f"def {name}(x: Sequence[float], P: Sequence[float], z: Sequence[float], {rargs}",
             "        ) -> tuple[_Row6, _Sym6, tuple[float, ...]]:",
             f'    """EKF update with z = ({doc_rows}) and R diagonal (r_angle for angles, r_rate for',
             "    rates): x, P after it and the (wrapped) residual y = z − h(x̄). The scalar updates",
             "    are linearised once at the prior x̄: together they are the batch update",
             '    K = P̄Hᵀ(HP̄Hᵀ + R)⁻¹ of filterpy\'s update(), without the inverse."""',
             "    x0, x1, x2, x3, x4, x5 = x",
             "    " + ", ".join(str(PSYM[k]) for k in PIDX) + " = P",
             "    b0, b1, b2, b3, b4, b5 = x0, x1, x2, x3, x4, x5      # the prior x̄",
             "    sf, cf, st, ct = _sin(x0), _cos(x0), _sin(x1), _cos(x1)"]
    # H rows that are not unit vectors: their non-zero entries, at x̄
    for i in rows:
        if nz[i] != [i] or H[i][i] != 1:
            for j in nz[i]:
                if not H[i][j].is_number:
                    lines.append(f"    H{i}{j} = {code(H[i][j])}")
    def mul(i: int, c: int, other: str) -> str:
        # a constant entry of H is written as the number it is (1: no product at all)
        v = H[i][c]
        if v == 1:
            return other
        return f"{other} * {sp.pycode(v)}" if v.is_number else f"{other} * H{i}{c}"

    ys = []
    for k, i in enumerate(rows):
        e = f"z[{k}] - ({code(h[i])})" if i >= 3 else f"z[{k}] - x{i}"
        if i in (0, 2):
            e = f"_wrap({e})"               # roll and yaw live on the circle
        lines.append(f"    y{i} = {e}")
        ys.append(f"y{i}")
    for n_done, i in enumerate(rows):
        unit = nz[i] == [i] and H[i][i] == 1
        r = "r_angle" if i < 3 else "r_rate"
        lines.append(f"    # --- measurement {i} ({'unit H row' if unit else 'H row at x̄'})")
        if unit:
            phs = [str(p(j, i)) for j in range(N)]
            for j in range(N):
                lines.append(f"    g{j} = {phs[j]}")
            lines.append(f"    s = g{i} + {r}")
            innov = f"y{i} - (x{i} - b{i})"
        else:
            for j in range(N):
                terms = [mul(i, c, str(p(j, c))) for c in nz[i]]
                lines.append(f"    g{j} = " + " + ".join(terms))
            lines.append("    s = " + " + ".join(mul(i, c, f"g{c}") for c in nz[i]) + f" + {r}")
            innov = f"y{i} - (" + " + ".join(mul(i, c, f"(x{c} - b{c})") for c in nz[i]) + ")"
        if n_done == 0:
            innov = f"y{i}"                 # the first update: x is still the prior
        lines.append("    k = 1.0 / s")
        lines.append(f"    e = ({innov}) * k")
        for j in range(N):
            lines.append(f"    x{j} += g{j} * e")
        for j in range(N):
            lines.append(f"    h = g{j} * k")
            lines.append("    " + "; ".join(f"{p(j, c)} -= h * g{c}" for c in range(j, N)))
    lines.append("    return ((x0, x1, x2, x3, x4, x5),")
    lines.append("            (" + ", ".join(str(PSYM[k]) for k in PIDX) + "),")
    lines.append(f"            ({', '.join(ys)}{',' if len(ys) == 1 else ''}))")
    return lines


HEADER = '''"""GENERATED by tools/gen_ekf.py — do not edit; change the generator and rerun it.

The flight EKF of gnc/estimator.py (docs/estimator.md) on plain floats, no numpy:
predict (filterpy's x ← F x + B u, P ← F P Fᵀ + Q) and the measurement updates of
eq. (20)-(21) as sequential scalar updates linearised at the prior (equal to the
batch update for a diagonal R). P is symmetric and stored once: the 21 entries of its
upper triangle, row by row (P_INDEX). tests/gnc/test_gnc_ekf_generated.py compares
it with filterpy's ExtendedKalmanFilter and fails when this file is stale.
"""
from __future__ import annotations

from math import cos as _cos
from math import sin as _sin
from typing import TYPE_CHECKING, Sequence

from falco_fsw.gnc.model import wrap_angle as _wrap

if TYPE_CHECKING:
    from typing import TypeAlias

    _Row3: TypeAlias = tuple[float, float, float]
    _Row6: TypeAlias = tuple[float, float, float, float, float, float]
    _Row9: TypeAlias = Sequence[float]
    _Sym6: TypeAlias = tuple[float, ...]     # 21 floats, P_INDEX

__all__ = ["P_INDEX", "body_rates", "euler_accel", "predict", "update_full", "update_rates"]

# (i, j) of each stored entry of P, i <= j
P_INDEX: tuple[tuple[int, int], ...] = %s
'''


def render() -> str:
    h, H = measurement_model()
    parts = [HEADER % (tuple(PIDX),)]
    for block in (gen_accel(), gen_rates(h), gen_predict(),
                  gen_update("update_full", [0, 1, 2, 3, 4, 5], h, H),
                  gen_update("update_rates", [3, 4, 5], h, H)):
        parts.append("\n\n" + "\n".join(block) + "\n")
    return "".join(parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the committed module is stale")
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        if OUT.read_text() != text:
            print(f"{OUT} is stale: run tools/gen_ekf.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
