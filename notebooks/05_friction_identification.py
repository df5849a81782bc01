# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 5 · Friction identification, Eqs. (21)–(26)
#
# Before the load experiments, the unloaded cylinder follows a reference
# while a finite-time convergent estimator (Moreno–Guzman) identifies the two
# parameters of the static friction model (21),
# $F_r = \nu\,v_p + F_{c0}\,\mathrm{sign}(v_p)$. This notebook shows the
# estimator as the machine has it (`design/friction_id.py`), derives its error
# dynamics from the generated update, checks the gain rule, and runs the
# identification in the design-model closed loop
# (`design.analysis.design_loop.simulate_identification`): convergence of $\hat\nu$ and
# $\hat F_{c0}$ and the identified friction curve.
#
# Errata are cited by equation number; `docs/errata.md` lists them as
# E-(number) with the test that pins each.

# %%
import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Markdown, display

from design import build_design, load_params
from design.analysis.design_loop import simulate_identification
from design.analysis.symbolic_latex import display_math, expression_to_sympy, symbolic_params
from design.controller import paper_gains
from design.friction import friction_force
from design.friction_id import (
    ERROR_BANDWIDTH_SAMPLES,
    GAIN_NAMES,
    friction_id_gains,
    friction_id_update,
    injection_phi1,
    injection_phi2,
    regressor,
    regressor_gram,
)
from design.machine import notebook_params_file

params = load_params(notebook_params_file())  # the machine's with HYDROSMC_MACHINE
design = build_design(params)

# %% [markdown]
# ## Regression form (22)–(23)
#
# Unloaded, Newton (1) reads $m_k\dot v_p = F_L - F_r(v_p)$ (22b). The
# friction model is linear in its parameters,
# $F_r = \Gamma\theta$ with the regressor $\Gamma = [v_p,\ \mathrm{sign}\,v_p]$
# and $\theta = [\nu,\ F_{c0}]^T$, so
# $\dot v_p = -\Gamma\theta/m_k + F_L/m_k$ (23). The machine's regressor times
# $\theta$ must be its friction model:

# %%
v_sx, nu_sx, fc_sx = ca.SX.sym("v"), ca.SX.sym("nu"), ca.SX.sym("F_c0")
v, nu, f_c0 = sp.Symbol("v_p", real=True), sp.Symbol(r"\nu", positive=True), \
    sp.Symbol("F_{c0}", positive=True)
basic = [(v_sx, [v]), (nu_sx, [nu]), (fc_sx, [f_c0])]
gamma_theta = expression_to_sympy(ca.mtimes(regressor(v_sx), ca.vertcat(nu_sx, fc_sx)), basic)[0]
model_21 = expression_to_sympy(friction_force(v_sx, nu_sx, fc_sx), basic)[0]
display(display_math(model_21, "F_r"))
assert sp.simplify(gamma_theta - model_21) == 0

# %% [markdown]
# ## The estimator (24)–(25) as generated
#
# One sample of `friction_id_update` with symbolic state, inputs, gains,
# sample time and mass. Estimator state $[\hat x_2, \hat\nu, \hat F_{c0}]$,
# measured $F_L$ and a velocity $v$ (the observer's $z_1$ on the bench), with
# $e = \hat x_2 - v$:

# %%
state_sx, gains_sx = ca.SX.sym("s", 3), ca.SX.sym("g", len(GAIN_NAMES))
f_l_sx = ca.SX.sym("F_L")
symbolic = symbolic_params(params, ["sample_time", "moving_mass"])
tau, m_k = symbolic.sympy_symbols
x2_hat, nu_hat, fc_hat = sp.symbols(r"\hat{x}_2 \hat{\nu} \hat{F}_{c0}", real=True)
f_l = sp.Symbol("F_L", real=True)
k1, mu1, mu2, k_nn, k_nc, k_cc, v_dead = (sp.Symbol(name, positive=True) for name in (
    "k_1", r"\mu_1", r"\mu_2", r"k_{\nu\nu}", r"k_{\nu c}", "k_{cc}", r"v_\mathrm{dead}"))
inputs = [(state_sx, [x2_hat, nu_hat, fc_hat]), (v_sx, [v]), (f_l_sx, [f_l]),
          (gains_sx, [k1, mu1, mu2, k_nn, k_nc, k_cc, v_dead]),
          (symbolic.casadi_vector, symbolic.sympy_symbols)]
update = expression_to_sympy(friction_id_update(symbolic.params, state_sx, v_sx, f_l_sx, gains_sx),
                             inputs)
rates = ((update - sp.Matrix([x2_hat, nu_hat, fc_hat])) / tau).applyfunc(sp.expand)
e = sp.Symbol("e", real=True)


def readable(expression):
    """Branches factored, written in e = x2_hat - v (display only)."""
    folded = sp.piecewise_fold(expression.subs(x2_hat, v + e))
    if isinstance(folded, sp.Piecewise):
        return sp.Piecewise(*[(sp.factor(sp.expand(value)), condition)
                              for value, condition in folded.args])
    return sp.collect(sp.expand(folded), [k1], sp.factor)


display(display_math(rates.applyfunc(readable), r"\frac{s_{k+1} - s_k}{\tau}"))
display(Markdown(r"with $e = \hat x_2 - v_p$; the generated update is "
                 r"$s_{k+1} = s_k + \tau\,(\ldots)$, explicit Euler at the PLC's sample time."))

# %% [markdown]
# ## Error dynamics (26), derived from the generated update
#
# Take the true plant (23) with $v = x_2$, constant $\theta$, and the errors
# $e = \hat x_2 - x_2$, $e_\theta = \hat\theta - \theta$. Subtracting (23) from
# the estimator's rates must give (outside the dead zone, $|v| \ge v_{dead}$)
#
# $$ \dot e = -k_1\phi_1(e) - \Gamma e_\theta/m_k, \qquad
#    \dot e_\theta = K_2\,\phi_2(e)\,\Gamma^T, \qquad K_2 = K_2^T > 0 . $$
#
# The print's (24a) has $+\Gamma\theta/m_k$ (the opposite sign of its own
# (23), and $\theta$ where $\hat\theta$ is meant) and its (24b), (26b) the
# opposite adaptation sign (**erratum (24)**, E-24): with the printed signs the
# estimate converges to $-\theta$. The second injection term is labelled
# $\phi_1$ again in the print; it is $\phi_2 = \phi_1'\phi_1$
# (**erratum (25b)**).

# %%
x2 = sp.Symbol("x_2", real=True)
theta = sp.Matrix([nu, f_c0])
e_nu, e_fc = sp.symbols(r"e_\nu e_{F_{c0}}", real=True)
gamma = sp.Matrix([[x2, sp.sign(x2)]])
plant_23 = (f_l - (gamma * theta)[0]) / m_k
moving = {v: x2}
substitution = {x2_hat: x2 + e, nu_hat: nu + e_nu, fc_hat: f_c0 + e_fc}
error_rate = sp.piecewise_fold(rates[0].subs(moving).subs(substitution) - plant_23)
theta_rate = rates[1:, 0].subs(moving).subs(substitution)
e_sx, m1_sx, m2_sx = ca.SX.sym("e"), ca.SX.sym("m1"), ca.SX.sym("m2")
phi_inputs = [(e_sx, [e]), (m1_sx, [mu1]), (m2_sx, [mu2])]
phi1 = expression_to_sympy(injection_phi1(e_sx, m1_sx, m2_sx), phi_inputs)[0]
phi2 = expression_to_sympy(injection_phi2(e_sx, m1_sx, m2_sx), phi_inputs)[0]
k2 = sp.Matrix([[k_nn, k_nc], [k_nc, k_cc]])
expected_error_rate = -k1 * phi1 - (gamma * sp.Matrix([e_nu, e_fc]))[0] / m_k
expected_theta_rate = k2 * gamma.T * phi2
# sign() and |.|^(1/2) are checked branch by branch: e of either sign, x_2 of
# either sign outside the dead zone (|x_2| = v_dead + w, w > 0)
r, w = sp.symbols("r w", positive=True)
for sign_e in (1, -1):
    for sign_x in (1, -1):
        branch = {e: sign_e * r, x2: sign_x * (v_dead + w)}
        assert sp.simplify((error_rate - expected_error_rate).subs(branch)) == 0, branch
        assert sp.simplify((theta_rate - expected_theta_rate).subs(branch)) == sp.zeros(2, 1)
# inside the dead zone the parameters are frozen
assert sp.simplify(theta_rate.subs({x2: v_dead * sp.Rational(1, 2)})) == sp.zeros(2, 1)
display(display_math(sp.Matrix([expected_error_rate, *expected_theta_rate]),
                     r"\frac{d}{dt}\begin{bmatrix} e \\ e_\theta \end{bmatrix}"))

# (25b): phi_2 = phi_1' phi_1 away from e = 0 (checked on both signs of e)
for sign in (1, -1):
    branch = {e: sign * sp.Symbol("r", positive=True)}
    assert sp.simplify((sp.diff(phi1, e) * phi1 - phi2).subs(branch)) == 0

# %% [markdown]
# ## Gain rule
#
# `friction_id_gains` ties every time constant to $\tau$. In the linear limit
# ($\mu_1 \to 0$) the fast pair $(e,\ w = -\Gamma e_\theta/m_k)$ has the
# characteristic polynomial $s^2 + k_1\mu_2 s + k_{2,\mathrm{eff}}\mu_2^2$; the rule
# puts its bandwidth at $\omega_e = 0.05/\tau$. Averaged over the planned
# motion (quasi-steady $e$), the parameter errors obey
# $\dot e_\theta = -\frac{\mu_2}{k_1 m_k} K_2 \langle\Gamma^T\Gamma\rangle e_\theta$;
# the rule's $K_2$ makes that matrix $\omega_\theta I$, so $\nu$ and $F_{c0}$
# converge at the same rate although $v$ and $\mathrm{sign}\,v$ are strongly
# correlated on this motion.

# %%
time = params.sample_time * np.arange(int(round(25.0 / params.sample_time)))
middle = params.stroke / 2
sines = ((0.06, 0.5 * np.pi), (0.02, 3.5 * np.pi))   # Sect. 3.2 reference [m], [rad/s]
reference = np.zeros((time.size, 3))
reference[:, 0] = middle
for amplitude, omega in sines:
    reference[:, 0] += amplitude * np.sin(omega * time)
    reference[:, 1] += amplitude * omega * np.cos(omega * time)
    reference[:, 2] -= amplitude * omega ** 2 * np.sin(omega * time)
VELOCITY_NOISE = 3e-3      # expected error of z_1 [m/s], measured: a few mm/s (notebook 4)
id_gains = friction_id_gains(params, reference[:, 1], VELOCITY_NOISE)
g = dict(zip(GAIN_NAMES, id_gains, strict=True))
display(Markdown("estimator gains: " + ", ".join(f"{k} = {v:.4g}" for k, v in g.items())))

omega_e = ERROR_BANDWIDTH_SAMPLES / params.sample_time
assert abs(g["k1"] * g["mu2"] - 2 * omega_e) < 1e-12 * omega_e        # critically damped pair
gram = regressor_gram(reference[:, 1], g["v_dead"])
k2_matrix = np.array([[g["k2_nu_nu"], g["k2_nu_c"]], [g["k2_nu_c"], g["k2_c_c"]]])
averaged = g["mu2"] / (g["k1"] * params.moving_mass) * k2_matrix @ gram
rate = averaged[0, 0]
assert np.allclose(averaged, rate * np.eye(2), atol=1e-9 * rate)      # one rate for both
assert np.all(np.linalg.eigvalsh(k2_matrix) > 0)                      # K2 positive definite
correlation = gram[0, 1] / np.sqrt(gram[0, 0] * gram[1, 1])
display(Markdown(rf"$\omega_e$ = {omega_e:g} rad/s, $\omega_\theta$ = {rate:.3g} 1/s; "
                 rf"correlation of $v$ and sign $v$ on the motion: {correlation:.3f}"))

# %% [markdown]
# ## Identification in the closed loop
#
# The unloaded cylinder follows the reference of Sect. 3.2,
# $x_{p,d} = x_{p,\max}/2 + 0.06\sin(0.5\pi t) + 0.02\sin(3.5\pi t)$ (m), in the
# loop of Fig. 5 whose friction compensation uses the *current* estimates
# (certainty equivalence, from zero). The estimator is fed with the load
# observer's $\hat v_p = z_1$ and $F_L$ from the pressures; the design plant's
# friction is the parameter file's $\nu$, $F_{c0}$, which the estimates must
# approach.

# %%
x0 = [middle, 0.0, 0.5 * params.area_ratio * params.supply_pressure, 0.5 * params.supply_pressure]
states, log = simulate_identification(design, x0, reference, paper_gains(params), id_gains)
nu_estimate, fc_estimate = log[:, 2], log[:, 3]

fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
axes[0].plot(time, reference[:, 0] * 1e3, label="reference $x_{p,d}$")
axes[0].plot(time, states[:-1, 0] * 1e3, ls="--", label="position $x_p$")
axes[0].set_ylabel("position [mm]")
axes[1].plot(time, nu_estimate, label=r"estimate $\hat\nu$")
axes[1].axhline(params.friction_viscous, color="k", ls="--", lw=0.8, label=r"plant $\nu$")
axes[1].set_ylabel(r"viscous coefficient $\nu$ [N s/m]")
axes[2].plot(time, fc_estimate, label=r"estimate $\hat F_{c0}$")
axes[2].axhline(params.friction_coulomb, color="k", ls="--", lw=0.8, label=r"plant $F_{c0}$")
axes[2].set_ylabel("Coulomb force $F_{c0}$ [N]")
axes[2].set_xlabel("time $t$ [s]")
for ax in axes:
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
fig.tight_layout()
plt.show()

settled = time >= 20.0
nu_error = np.abs(nu_estimate[settled] / params.friction_viscous - 1).max()
fc_error = np.abs(fc_estimate[settled] / params.friction_coulomb - 1).max()
tracking_rms = np.sqrt(np.mean((states[:-1, 0] - reference[:, 0])[time >= 1.0] ** 2))
display(Markdown(f"worst error for t ≥ 20 s: ν̂ {nu_error:.1%}, F̂_c0 {fc_error:.1%}; "
                 f"tracking RMS {tracking_rms * 1e3:.2f} mm"))
# 5 %: the identification requirement, for every sample in [20 s, 25 s]
assert nu_error < 0.05 and fc_error < 0.05
# 1/e in ~2 s at omega_theta: half-way after a few seconds, not instantly
halfway = time[np.argmax(np.abs(fc_estimate / params.friction_coulomb - 1) < 0.5)]
assert 0.1 < halfway < 10.0

# %% [markdown]
# ## The identified friction curve (Fig. 4)
#
# The identified model (21) with the final estimates, against the plant's
# friction, and against the "measured" friction the paper computes off-line
# from (22b), $F_r = F_L - m_k\ddot x_{p,d}$: with accurate tracking the
# reference's analytic acceleration replaces the unmeasured one. The off-line
# points scatter around the curve by the tracking and pressure dynamics, and
# near $v_p = 0$, where the piston sticks and friction is a reaction force,
# not (21).

# %%
after = time >= 5.0
hydraulic = params.piston_area * (states[:-1, 2] - params.area_ratio * states[:-1, 3])
offline = hydraulic - params.moving_mass * reference[:, 2]
speeds = np.linspace(-0.35, 0.35, 701)
identified = friction_force(speeds, nu_estimate[-1], fc_estimate[-1])
plant_curve = friction_force(speeds, params.friction_viscous, params.friction_coulomb)
fig, ax = plt.subplots(figsize=(7, 4.5))
ax.plot(reference[after, 1] * 1e3, offline[after], ".", ms=1, alpha=0.3, color="C7",
        label=r"off-line from (22b): $F_L - m_k\ddot x_{p,d}$")
ax.plot(speeds * 1e3, plant_curve, "k--", lw=1, label="plant friction")
ax.plot(speeds * 1e3, identified, lw=1.5,
        label=rf"identified: $\hat\nu$ = {nu_estimate[-1]:.1f} N s/m, "
              rf"$\hat F_{{c0}}$ = {fc_estimate[-1]:.1f} N")
ax.set_xlabel("piston velocity $v_p$ [mm/s]")
ax.set_ylabel("friction force $F_r$ [N]")
ax.set_ylim(-60, 60)
ax.grid(True, alpha=0.3)
ax.legend(fontsize=8)
plt.show()

# away from standstill the off-line points follow the identified curve
fast = after & (np.abs(reference[:, 1]) > g["v_dead"])
residual = offline[fast] - friction_force(reference[fast, 1], nu_estimate[-1], fc_estimate[-1])
display(Markdown(f"off-line minus identified for |v| > v_dead: median {np.median(residual):.2f} N, "
                 f"RMS {np.sqrt(np.mean(residual ** 2)):.2f} N"))
# median within a tenth of F_c0: the curve runs through the cloud, not beside it
assert abs(np.median(residual)) < 0.1 * params.friction_coulomb
