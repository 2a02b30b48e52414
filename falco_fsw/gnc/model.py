"""The reference attitude model of section 3.1: eq. (39) with (9), (21), (23), (30), (36)-(38).

Generalised coordinates q = (φ, θ, ψ) (roll, pitch, yaw), Tait-Bryan with
R_J^B = R_φ R_θ R_ψ (eq. 11); body axis x̂ from the centre of mass to the nose.

    M(q) q̈ + C(q, q̇) q̇ = W_ηᵀ(q) τ_B + A1 (q − q_o) + A2 (q̇ − q̇_o)       eq. (39)

G(q) = 0 (eq. 26). The Coriolis matrix comes from the Christoffel symbols of the
first kind of M (eq. 9), with the partial derivatives of M taken analytically from
those of W_η, so the model is exact (no finite differences) and M' − 2C is
skew-symmetric, which is what makes the kinetic energy conserved without torque.

Euler angles are singular at θ = ±π/2 (W_η loses rank): this model is the
reference for design and for checks where the angles are defined; the simulated
vehicle integrates a quaternion.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, cast

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from falco_fsw.gnc._typing import FloatArray, Vector

__all__ = ["W_eta", "W_eta_partials", "mass_matrix", "mass_matrix_partials", "coriolis_matrix",
           "attitude_qddot", "omega_from_qdot", "qdot_from_omega", "kinetic_energy",
           "aero_matrices"]


def wrap_angle(a: float) -> float:
    """An angle on the circle, mapped to (−π, π] (roll and yaw are; pitch is not)."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def W_eta(q: Vector) -> FloatArray:
    """Euler-rate to body-rate map, ω = W_η(q) q̇, eq. (20)-(21)."""
    phi, theta = float(q[0]), float(q[1])
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return np.array([[1.0, 0.0, -st],
                     [0.0, cf, sf * ct],
                     [0.0, -sf, cf * ct]])


def W_eta_partials(q: Vector) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(∂W_η/∂φ, ∂W_η/∂θ, ∂W_η/∂ψ) of eq. (21), analytically; W_η does not depend on ψ."""
    phi, theta = float(q[0]), float(q[1])
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    d_phi = np.array([[0.0, 0.0, 0.0],
                      [0.0, -sf, cf * ct],
                      [0.0, -cf, -sf * ct]])
    d_theta = np.array([[0.0, 0.0, -ct],
                        [0.0, 0.0, -sf * st],
                        [0.0, 0.0, -cf * st]])
    return d_phi, d_theta, np.zeros((3, 3))


def mass_matrix(q: Vector, J: ArrayLike) -> FloatArray:
    """M(q) = W_ηᵀ J W_η, eq. (23)."""
    W = W_eta(q)
    Jf: FloatArray = np.asarray(J, dtype=float)
    return W.T @ Jf @ W


def mass_matrix_partials(q: Vector, J: ArrayLike) -> FloatArray:
    """D[k] = ∂M/∂q_k (shape (3, 3, 3)), from the product rule on eq. (23)."""
    Jf: FloatArray = np.asarray(J, dtype=float)
    W = W_eta(q)
    WtJ = W.T @ Jf
    D = np.empty((3, 3, 3))
    for k, dW in enumerate(W_eta_partials(q)):
        X = WtJ @ dW
        D[k] = X + X.T
    return D


def coriolis_matrix(q: Vector, qdot: ArrayLike, J: ArrayLike) -> FloatArray:
    """C(q, q̇) from the Christoffel symbols of the first kind of M, eq. (9).

    c_ij = Σ_k ½ (∂m_ij/∂q_k + ∂m_ik/∂q_j − ∂m_kj/∂q_i) q̇_k
    """
    D = mass_matrix_partials(q, J)            # D[k, i, j] = ∂m_ij/∂q_k
    qd: FloatArray = np.asarray(qdot, dtype=float)
    term1 = np.tensordot(qd, D, axes=(0, 0))  # Σ_k D[k, i, j] q̇_k
    term2 = D @ qd                            # [j, i] = Σ_k D[j, i, k] q̇_k
    term3: FloatArray = np.einsum("ikj,k->ij", D, qd)     # Σ_k D[i, k, j] q̇_k
    return 0.5 * (term1 + term2.T - term3)


def aero_matrices(C1: float, C2: float) -> tuple[FloatArray, FloatArray]:
    """A1, A2 of eq. (38): restoring and damping moments on pitch and yaw, none on roll."""
    return np.diag([0.0, -C1, -C1]), np.diag([0.0, -C2, -C2])


def attitude_qddot(q: ArrayLike, qdot: ArrayLike, tau_body: ArrayLike, J: ArrayLike, C1: float = 0.0,
                   C2: float = 0.0, q_wind: ArrayLike = (0.0, 0.0, 0.0),
                   qdot_wind: ArrayLike = (0.0, 0.0, 0.0)) -> FloatArray:
    """q̈ from eq. (39): M q̈ = W_ηᵀ τ_B (eq. 30) + A* (eq. 36-37) − C q̇, G = 0 (eq. 26).

    tau_body is (τx, τy, τz) in N·m on body axes (eq. 31 gives it as B R);
    C1 in N·m/rad, C2 in N·m·s/rad; q_wind = (0, θ_o, ψ_o), φ_o = 0 (section 3.1.3).
    """
    qa: FloatArray = np.asarray(q, dtype=float)
    qd: FloatArray = np.asarray(qdot, dtype=float)
    Jf: FloatArray = np.asarray(J, dtype=float)
    tau: FloatArray = np.asarray(tau_body, dtype=float)
    qw: FloatArray = np.asarray(q_wind, dtype=float)
    qdw: FloatArray = np.asarray(qdot_wind, dtype=float)
    W = W_eta(qa)
    M = W.T @ Jf @ W
    rhs = W.T @ tau - coriolis_matrix(qa, qd, Jf) @ qd
    A1, A2 = aero_matrices(C1, C2)
    rhs += A1 @ (qa - qw) + A2 @ (qd - qdw)  # eq. (37)
    # numpy's stubs type solve() as floating[Any]; on float64 operands it is float64
    return cast("FloatArray", np.linalg.solve(M, rhs))


def omega_from_qdot(q: Vector, qdot: ArrayLike) -> FloatArray:
    """Body rates from Euler rates, eq. (20)."""
    qd: FloatArray = np.asarray(qdot, dtype=float)
    return W_eta(q) @ qd


def qdot_from_omega(q: Vector, omega: ArrayLike) -> FloatArray:
    """Euler rates from body rates (inverse of eq. 20); singular at θ = ±π/2."""
    w: FloatArray = np.asarray(omega, dtype=float)
    return cast("FloatArray", np.linalg.solve(W_eta(q), w))     # float64 operands: float64 (see above)


def kinetic_energy(q: Vector, qdot: ArrayLike, J: ArrayLike) -> float:
    """K = ½ q̇ᵀ M q̇, eq. (22)."""
    qd: FloatArray = np.asarray(qdot, dtype=float)
    return 0.5 * float(qd @ mass_matrix(q, J) @ qd)
