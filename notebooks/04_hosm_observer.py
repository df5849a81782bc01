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
# # 4 · HOSM differentiator and load observer, Eqs. (27)–(39)
#
# The velocity and the load force are not measured. Sect. 3.3 estimates them
# with Levant's robust exact differentiator of order $n = 3$ applied to the
# measured position, with the known part of the acceleration fed in
# (observer (35), sampled as (39)). This notebook shows, from the machine's
# own expressions (`design/differentiator.py`, `design/hosm_observer.py`):
#
# * the differentiator (28) and its proper discretisation (32), with the
#   errata entries where the print differs;
# * why the Taylor terms of (32) matter: accuracy with and without them, and
#   the accuracy scaling $|\sigma_i| \propto \tau^{\,n-i+1}$ of (33) on
#   log–log axes;
# * the gain rules and the paper's preset;
# * the load observer (39) as the machine has it, and its estimates in the
#   design-model closed loop.
#
# Errata are cited by equation number; `docs/errata.md` lists them as E-(number)
# with the test that pins each.

# %%
import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Markdown, display

from design import build_design, load_params
from design.analysis.design_loop import simulate_closed_loop
from design.analysis.symbolic_latex import display_math, expression_to_sympy, symbolic_params
from design.controller import VARIANT_MODES, initial_state, paper_gains
from design.differentiator import (
    differentiator,
    differentiator_step_expr,
    homogeneous_exponents,
    levant_gains,
    non_recursive_coefficients,
    paper_preset_gains,
    pole_placement_gains,
)
from design.hosm_observer import (
    default_observer_gains,
    hosm_observer_update,
    load_amplitude_bound,
    load_force_estimate,
    load_lipschitz_bound,
)
from design.machine import notebook_machine, notebook_params_file
from design.scaling import scaled_motions

params = load_params(notebook_params_file())  # the machine's with HYDROSMC_MACHINE
#: The paper's bench (no HYDROSMC_MACHINE): the claims about the paper's own numbers are
#: checked only there; on a machine "the paper's gains" are its parameter file's.
PAPER = notebook_machine() is None
design = build_design(params)
ORDER = 3

# %% [markdown]
# ## The differentiator (28) and its discretisation (32), as generated
#
# With $\sigma = z_0 - f$ and the signed power $\lceil s\rfloor^p = |s|^p\,\mathrm{sign}(s)$,
# Levant's differentiator in the non-recursive form is
#
# $$ \dot z_i = -\mu_i \lceil\sigma\rfloor^{\frac{n-i}{n+1}} + z_{i+1}\quad (i < n), \qquad
#    \dot z_n = -\mu_n\,\mathrm{sign}(\sigma). $$
#
# The print calls this the recursive form (**erratum (28)**, a label) and
# writes the exponent of the error dynamics (29) as $(n-i+1)/(n+1)$, the
# exponent of the accuracy (31) (**erratum (29)**). The proper discretisation
# advances every $z_i$ by its own Taylor polynomial of the derivative chain,
# each row with its own gain; the print's (32) uses $\mu_0$ in every row and no
# gain in the last (**erratum (32)**). Below: one sample of the machine's
# update, `differentiator_step_expr`, with symbolic gains and sample time.

# %%
z_sx, f_sx, tau_sx, mu_sx = ca.SX.sym("z", 4), ca.SX.sym("f"), ca.SX.sym("tau"), ca.SX.sym("mu", 4)
z = sp.symbols("z_0:4", real=True)
f, tau = sp.Symbol("f", real=True), sp.Symbol(r"\tau", positive=True)
mu = sp.symbols(r"\mu_0:4", positive=True)
step_inputs = [(z_sx, z), (f_sx, [f]), (tau_sx, [tau]), (mu_sx, mu)]
step = expression_to_sympy(differentiator_step_expr(z_sx, f_sx, tau_sx, mu_sx), step_inputs)
euler = expression_to_sympy(differentiator_step_expr(z_sx, f_sx, tau_sx, mu_sx, taylor=False),
                            step_inputs)
display(display_math(step, r"z_{k+1}"))

sigma = z[0] - f
exponents = homogeneous_exponents(ORDER)
assert [sp.nsimplify(e) for e in exponents] == [sp.Rational(3, 4), sp.Rational(1, 2),
                                                sp.Rational(1, 4), 0]
for i in range(ORDER + 1):
    # each row injects its own gain (erratum (32)) with the exponent (n-i)/(n+1)
    at_sigma = step[i].subs({z[j]: 0 for j in range(1, ORDER + 1)})
    assert sp.diff(at_sigma, mu[i]) != 0
    assert all(sp.diff(at_sigma, mu[j]) == 0 for j in range(ORDER + 1) if j != i)
    # Taylor part: sum_j tau^j / j! z_{i+j}
    taylor_part = sp.expand(step[i] - step[i].subs({z[j]: 0 for j in range(i + 1, ORDER + 1)}))
    expected = sum(tau ** j / sp.factorial(j) * z[i + j] for j in range(1, ORDER - i + 1))
    assert sp.simplify(taylor_part - expected) == 0, (i, taylor_part)
    # without Taylor terms only tau z_{i+1} survives
    euler_part = sp.expand(euler[i] - euler[i].subs({z[j]: 0 for j in range(i + 1, ORDER + 1)}))
    assert sp.simplify(euler_part - (tau * z[i + 1] if i < ORDER else 0)) == 0

# %% [markdown]
# ## Why the Taylor terms matter
#
# Test signal $f(t) = \sin t$ (so $|f^{(4)}| \le L = 1$), Levant's gains for
# $L = 1$, sampled at $\tau$ = 10 ms, started from $z = 0$. The errors
# $|z_i - f^{(i)}|$ at the sample instants are shown for the proper
# discretisation (32) and for plain Euler of (28) (the same update without the
# $\tau^j/j!$, $j \ge 2$, terms). After convergence the Euler version is stuck
# at an error of order $\tau$ in $z_1$ and $z_2$ (half a sample of lag); with
# the Taylor terms the errors are orders of magnitude smaller.

# %%
unit_gains = levant_gains(ORDER, 1.0)
z_in, f_in, tau_in = ca.SX.sym("z", 4), ca.SX.sym("f"), ca.SX.sym("tau")
variants = {
    "proper (32), Taylor terms": differentiator(ORDER, unit_gains),
    "Euler, no Taylor terms": ca.Function(
        "euler3", [z_in, f_in, tau_in],
        [differentiator_step_expr(z_in, f_in, tau_in, unit_gains, taylor=False)]),
}


def run(step_function, sample_time, horizon):
    """Errors |z_i(t_k) - f^(i)(t_k)| (4, N) for f = sin t, z(0) = 0."""
    samples = int(round(horizon / sample_time))
    t = sample_time * np.arange(samples)
    estimates = np.asarray(step_function.mapaccum(samples)(np.zeros(4), np.sin(t)[None, :],
                                                            sample_time))
    estimates = np.hstack([np.zeros((4, 1)), estimates[:, :-1]])   # z_k uses f_0..f_{k-1}
    exact = np.stack([np.sin(t), np.cos(t), -np.sin(t), -np.cos(t)])
    return t, np.abs(estimates - exact)


fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
units = ["[–]", "[1/s]", "[1/s²]", "[1/s³]"]
for label, function in variants.items():
    t, error = run(function, 0.01, 30.0)
    for i, ax in enumerate(axes.flat):
        ax.semilogy(t, np.maximum(error[i], 1e-16), label=label, lw=0.8)
for i, ax in enumerate(axes.flat):
    ax.set_title(f"$|z_{i} - f^{{({i})}}|$", fontsize=9)
    ax.set_ylabel(f"error {units[i]}")
    ax.grid(True, which="both", alpha=0.3)
for ax in axes[1]:
    ax.set_xlabel("time $t$ [s]")
axes[0, 0].legend(fontsize=8)
fig.suptitle(r"$f = \sin t$, $\tau$ = 10 ms, Levant gains for $L = 1$", fontsize=10)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Accuracy scaling, Eq. (33)
#
# In the absence of noise the sampled differentiator reaches
# $|\sigma_i| \le \bar\mu_i \tau^{\,n-i+1}$. The largest error after the
# transient (second half of 30 s) is plotted against $\tau$ on log–log axes
# with reference lines of slope $n - i + 1$ = 4, 3, 2, 1. The asserts check
# the fitted slopes: within 0.3 of $n-i+1$ with the Taylor terms, and at most
# about 1 for $z_1, z_2$ without them.

# %%
sample_times = np.geomspace(2e-3, 5e-2, 6)
worst = {label: [] for label in variants}
for label, function in variants.items():
    for sample_time in sample_times:
        t, error = run(function, sample_time, 30.0)
        worst[label].append(error[:, t > 15.0].max(axis=1))
    worst[label] = np.array(worst[label])            # (len(tau), 4)

slopes = {label: np.polyfit(np.log(sample_times), np.log(w), 1)[0] for label, w in worst.items()}
fig, axes = plt.subplots(1, 4, figsize=(13, 3.6))
for i, ax in enumerate(axes):
    for label, w in worst.items():
        ax.loglog(sample_times * 1e3, w[:, i], "o-", ms=4,
                  label=f"{label}: slope {slopes[label][i]:.2f}")
    anchor = worst["proper (32), Taylor terms"][0, i]
    ax.loglog(sample_times * 1e3, anchor * (sample_times / sample_times[0]) ** (ORDER - i + 1),
              "k--", lw=0.8, label=f"slope {ORDER - i + 1}")
    ax.set_xlabel(r"sample time $\tau$ [ms]")
    ax.set_xticks([2, 5, 10, 20, 50], labels=["2", "5", "10", "20", "50"])
    ax.minorticks_off()
    ax.set_ylabel(f"max $|z_{i} - f^{{({i})}}|$ {units[i]}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
fig.tight_layout()
plt.show()

taylor_slopes, euler_slopes = slopes["proper (32), Taylor terms"], slopes["Euler, no Taylor terms"]
for i in range(ORDER + 1):
    assert abs(taylor_slopes[i] - (ORDER - i + 1)) < 0.3, (i, taylor_slopes[i])
assert np.all(euler_slopes[1:3] < 1.3)           # Euler: first order only for z_1, z_2
display(Markdown("fitted slopes, proper: " + ", ".join(f"{s:.2f}" for s in taylor_slopes)
                 + "; Euler: " + ", ".join(f"{s:.2f}" for s in euler_slopes)))

# %% [markdown]
# ## Gain rules and the paper's preset
#
# The differentiator is homogeneous: for a signal with $|f^{(n+1)}| \le L$ the
# gains scale as $\mu_i = \tilde\lambda_{n-i} L^{(i+1)/(n+1)}$.
# `levant_gains` uses Levant's (2003) sequence converted to the non-recursive
# form; `pole_placement_gains` places all eigenvalues of the linear
# (degree-0) member of the family at one point.
#
# The controller's default gains (`default_observer_gains`) are Levant's with
# $L$ from the bench (`load_lipschitz_bound`, derivation in `docs/observer.md`):
# the load the piston can hold deviates from mid-range by at most
# $F_\mathrm{amp}$ (half the push-to-pull range), and the load cylinder's force
# loop has a bandwidth $\omega_b$, so Bernstein's inequality gives
# $|\ddot F_\mathrm{ext}| \le \omega_b^2 F_\mathrm{amp}$ and
# $L = \omega_b^2 F_\mathrm{amp}/m_k$ in (37).
#
# The paper's preset $\mu = (15, 85, 212.8, 200)$ is given without a rule;
# read through Levant's coefficients, each row corresponds to a different,
# much smaller $L$:

# %%
paper = paper_preset_gains(params)
coefficients = non_recursive_coefficients(ORDER)
implied_l = [(paper[i] / coefficients[i]) ** ((ORDER + 1) / (i + 1)) for i in range(ORDER + 1)]
rows = ["| | $\\mu_0$ | $\\mu_1$ | $\\mu_2$ | $\\mu_3$ |", "|---|---|---|---|---|",
        "| paper preset | " + " | ".join(f"{g:g}" for g in paper) + " |",
        "| Levant, $L$ = 1 | " + " | ".join(f"{g:.3g}" for g in levant_gains(ORDER, 1.0)) + " |",
        "| pole placement, $L$ = 1 | " + " | ".join(
            f"{g:.3g}" for g in pole_placement_gains(ORDER, 1.0)) + " |",
        "| $L$ implied by the preset row [m/s⁴] | " + " | ".join(
            f"{v:.0f}" for v in implied_l) + " |",
        f"| designed: Levant, $L$ = {load_lipschitz_bound(params):.3g} m/s⁴ | " + " | ".join(
            f"{g:.4g}" for g in default_observer_gains(params)) + " |"]
display(Markdown("\n".join(rows)))
# homogeneity: gains for L are the unit gains scaled by L^((i+1)/(n+1))
scale = 37.0
assert np.allclose(levant_gains(ORDER, scale),
                   levant_gains(ORDER, 1.0) * scale ** ((np.arange(4) + 1) / 4), rtol=1e-12)
# the designed gains: Levant's sequence with L = omega_b^2 F_amp / m_k
lipschitz = load_lipschitz_bound(params)
assert abs(lipschitz - params.observer_load_bandwidth ** 2 * load_amplitude_bound(params)
           / params.moving_mass) <= 1e-12 * lipschitz
assert np.allclose(default_observer_gains(params), levant_gains(ORDER, lipschitz), rtol=1e-12)
assert np.allclose(paper_gains(params)[5:], default_observer_gains(params), rtol=0)
# the preset's linear part s^4 + mu_0 s^3 + ... + mu_3 is Hurwitz
linear_poles = np.roots([1.0, *paper])
assert np.all(linear_poles.real < 0)
display(Markdown("eigenvalues of the preset's linear part: "
                 + ", ".join(f"{p:.2f}" for p in linear_poles)
                 + f" 1/s; the implied $L$ spans {min(implied_l):.0f}–{max(implied_l):.0f} m/s⁴"))

# %% [markdown]
# ## The load observer (35)–(39) as generated
#
# For the piston, $\ddot x_p = (F_L - F_r - F_\mathrm{ext})/m_k$. The observer is
# the differentiator of $x_p$ with the known acceleration
# $a = (F_L - \hat F_r)/m_k$ added to the $z_1$ row, so that
# $z_2 \to -F_\mathrm{ext}/m_k$ and the estimate is
# $\hat F_\mathrm{ext} = -m_k z_2$ (the print's (38) has $+m_k z_2$,
# **erratum (38)**; its (35) has exponent 1/4 in the $z_0$ row,
# **erratum (35)**). In the sampled form every Taylor term uses the full
# derivative of the state it advances, so the $\tau^2/2$ term of $z_0$ carries
# $z_2 + a$; the print's (39) has $z_2$ alone (**erratum (39)**).
# `hosm_observer_update`, with symbolic $\tau$ and $m_k$:

# %%
symbolic = symbolic_params(params, ["sample_time", "moving_mass"])
x_p_sx, a_sx = ca.SX.sym("x_p"), ca.SX.sym("a")
x_p, a = sp.Symbol("x_p", real=True), sp.Symbol("a", real=True)
observer_inputs = [(z_sx, z), (x_p_sx, [x_p]), (a_sx, [a]), (mu_sx, mu),
                   (symbolic.casadi_vector, symbolic.sympy_symbols)]
observer = expression_to_sympy(hosm_observer_update(symbolic.params, z_sx, x_p_sx, a_sx, mu_sx),
                               observer_inputs)
tau_p, m_k = symbolic.sympy_symbols
display(display_math(observer, r"z_{k+1}"))
display(display_math(expression_to_sympy(load_force_estimate(symbolic.params, z_sx),
                                         observer_inputs)[0], r"\hat F_\mathrm{ext}"))

# with a = 0 the observer is the differentiator (32) of x_p
differentiator_of_x = step.subs({f: x_p, tau: tau_p})
assert sp.simplify(observer.subs(a, 0) - differentiator_of_x) == sp.zeros(4, 1)
# the known input enters through the derivative chain: tau^2/2 in z_0, tau in z_1
assert sp.simplify(sp.diff(observer[0], a) - tau_p ** 2 / 2) == 0     # erratum (39): print has 0
assert sp.simplify(sp.diff(observer[1], a) - tau_p) == 0
assert sp.diff(observer[2], a) == 0 and sp.diff(observer[3], a) == 0
assert sp.simplify(expression_to_sympy(load_force_estimate(symbolic.params, z_sx),
                                       observer_inputs)[0] + m_k * z[2]) == 0   # erratum (38)

# %% [markdown]
# ## Estimates in the design-model closed loop
#
# The full controller step (observer, friction compensation, cascade, law
# (11)) closes the loop on the design model (`design.analysis.design_loop`) with the
# paper's cascade gains and the designed observer gains (the controller's
# defaults). The piston holds 0.1 m while a load
# $F_\mathrm{ext} = 300\,\mathrm{N} + 40\,\mathrm{N}\sin(\pi t/2)$ is faded in over
# 1.5 s, then, from 2 s, makes the sine-squared move of experiment 1 to 0.18 m
# in 2 s. Errors are taken after the fade-in.
#
# Two plants: with the identified friction (21), and with its viscous part
# only. With Coulomb friction the loop hunts around standstill: the
# compensation $F_{c0}\,\mathrm{sign}(\hat v_p)$ and the observer's known input
# switch by $2F_{c0}$ whenever $z_1$ crosses zero, which the differentiator has
# to absorb. Without it the load estimate is several times closer.
#
# With the paper's preset instead, the same run is lost: the fade-in has
# $|\ddot F_\mathrm{ext}|$ of several hundred N/s², above what the preset's
# $L$ of a few hundred m/s⁴ allows ($L m_k \approx 110$–$380$ N/s²), the
# velocity estimate breaks away and the loop, which feeds it back, runs away
# (`docs/observer.md` has the systematic study).

# %%
tau_value = params.sample_time
if PAPER:                                              # sine-squared move 0.10 -> 0.18 m
    x_start, height, duration, load_mean, load_ripple = 0.1, 0.08, 2.0, 300.0, 40.0
else:                                                  # the machine's scaled move, its loads
    motion = scaled_motions(params)
    x_start, height = motion.move_from, motion.move_to - motion.move_from
    duration = max(2.0, motion.move_time)
    load_mean, load_ripple = (0.31 * params.observer_load_amplitude,
                              0.04 * params.observer_load_amplitude)
start = 2.0
samples = int(round((start + duration + 2.0) / tau_value))     # 6000 on the bench
t = tau_value * np.arange(samples)
phase = np.clip(t - start, 0.0, duration)
rate = np.pi / (2 * duration)
moving = (t > start) & (t < start + duration)
reference = np.stack([x_start + height * np.sin(rate * phase) ** 2,
                      np.where(moving, height * rate * np.sin(2 * rate * phase), 0.0),
                      np.where(moving, 2 * height * rate ** 2 * np.cos(2 * rate * phase), 0.0)],
                     axis=1)
fade = np.clip(t / 1.5, 0.0, 1.0)
load = (load_mean + load_ripple * np.sin(0.5 * np.pi * t)) * fade ** 2 * (3 - 2 * fade)  # smooth
load_curvature = np.gradient(np.gradient(load, tau_value), tau_value)
# (37) for the designed L everywhere; above the preset's smallest L during the fade
assert np.abs(load_curvature).max() <= lipschitz * params.moving_mass
if PAPER:
    assert np.abs(load_curvature).max() > 2 * min(implied_l) * params.moving_mass
p_b0 = params.supply_pressure / (1 + params.area_ratio)
x0 = np.array([x_start, 0.0, params.area_ratio * p_b0, p_b0])
gains, modes = paper_gains(params), np.array(VARIANT_MODES["proposed"])
plants = {"identified friction (21)": dict(),
          "viscous friction only": dict(coulomb=0.0)}
runs = {}
for label, friction in plants.items():
    controller_gains = gains.copy()
    if friction.get("coulomb") == 0.0:
        controller_gains[4] = 0.0                        # F_c0 known to be zero
    states, loop_log = simulate_closed_loop(design, x0, initial_state(params, x_start),
                                            reference, load, controller_gains, modes, **friction)
    runs[label] = states, loop_log

states, loop_log = runs["identified friction (21)"]
fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
axes[0].plot(t, reference[:, 0] * 1e3, label="reference $x_{p,d}$")
axes[0].plot(t, states[:-1, 0] * 1e3, ls="--", label="position $x_p$")
axes[0].set_ylabel("position [mm]")
axes[1].plot(t, loop_log[:, 0] * 1e3, lw=0.6, color="C1", label=r"estimate $\hat v_p = z_1$")
axes[1].plot(t, states[:-1, 1] * 1e3, lw=0.6, color="C0", label="true $v_p$")
axes[1].set_ylabel("velocity [mm/s]")
axes[2].plot(t, load, label=r"true $F_\mathrm{ext}$")
axes[2].plot(t, loop_log[:, 1], lw=0.8, ls="--", label=r"estimate $\hat F_\mathrm{ext} = -m_k z_2$")
axes[2].set_ylabel("load force [N]")
axes[2].set_xlabel("time $t$ [s]")
axes[0].set_title("design-model loop, identified friction", fontsize=9)
for ax in axes:
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
fig.tight_layout()
plt.show()

preset_states, _ = simulate_closed_loop(design, x0, initial_state(params, x_start), reference,
                                        load, paper_gains(params, observer_gains=paper), modes)

settled = t > 2.0                                      # load faded in
rows = ["| plant | RMS $\\hat v_p - v_p$ [mm/s] | RMS $\\hat F_\\mathrm{ext} - F_\\mathrm{ext}$ [N] "
        "| max $|x_p - x_{p,d}|$ [mm] |", "|---|---|---|---|"]
metrics = {}
for label, (states, loop_log) in runs.items():
    velocity_rms = np.sqrt(np.mean((loop_log[:, 0] - states[:-1, 1])[settled] ** 2))
    load_rms = np.sqrt(np.mean((loop_log[:, 1] - load)[settled] ** 2))
    tracking = np.abs(states[:-1, 0] - reference[:, 0])[settled].max()
    metrics[label] = velocity_rms, load_rms, tracking
    rows.append(f"| {label} | {velocity_rms * 1e3:.2f} | {load_rms:.2f} | {tracking * 1e3:.2f} |")
display(Markdown("\n".join(rows)))
peak_speed = np.abs(reference[:, 1]).max()
preset_error = np.abs(preset_states[:-1, 0] - reference[:, 0]).max()
display(Markdown(f"paper's preset: largest position error {preset_error * 1e3:.3g} mm "
                 "(the design model has no end stops)"))
if PAPER:   # the paper's numbers; a machine's depend on its designed gains
    # with Coulomb switching: load within a few percent of its ~340 N peak, position within 3 mm
    assert metrics["identified friction (21)"][1] < 0.05 * load.max()
    assert metrics["identified friction (21)"][2] < 3e-3
    # the paper's preset loses the same run: the piston leaves the 0.1-0.18 m band
    assert not np.isfinite(preset_error) or preset_error > 0.1
    # viscous only: the load estimate within 1 % of the load, position within 1 mm
    assert metrics["viscous friction only"][1] < 0.01 * load.max()
    assert metrics["viscous friction only"][2] < 1e-3

# %% [markdown]
# ### The sampled loop's chattering at standstill
#
# Even without Coulomb friction the velocity estimate is not exact at rest:
# the discrete differentiator's sign terms, closed through the valve, settle
# into a small limit cycle with a period of four samples (250 Hz at
# $\tau$ = 1 ms). It sets the floor of the velocity RMS in the table above. Zoom
# on the standstill after the move (viscous friction only):

# %%
states, loop_log = runs["viscous friction only"]
rest = t > start + duration + 0.5
velocity_rest = states[:-1, 1][rest]
spectrum = np.abs(np.fft.rfft(velocity_rest - velocity_rest.mean()))
frequencies = np.fft.rfftfreq(velocity_rest.size, tau_value)
dominant = frequencies[np.argmax(spectrum)]
zoom = (t > start + duration + 1.0) & (t < start + duration + 1.03)
fig, (ax_v, ax_u) = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
ax_v.plot(t[zoom] * 1e3, states[:-1, 1][zoom] * 1e3, ".-", label="true $v_p$")
ax_v.plot(t[zoom] * 1e3, loop_log[zoom, 0] * 1e3, ".--", label=r"estimate $\hat v_p$")
ax_v.set_ylabel("velocity [mm/s]")
ax_u.plot(t[zoom] * 1e3, loop_log[zoom, 3], ".-")
ax_u.set_ylabel("valve input $u$ [–]")
ax_u.set_xlabel("time $t$ [ms]")
for ax in (ax_v, ax_u):
    ax.grid(True, alpha=0.3)
ax_v.legend(fontsize=8)
fig.tight_layout()
plt.show()
display(Markdown(f"standstill: |v_p| ≤ {np.abs(velocity_rest).max() * 1e3:.1f} mm/s, "
                 f"|u| ≤ {np.abs(loop_log[rest, 3]).max():.3f}, dominant frequency "
                 f"{dominant:.0f} Hz"))
if PAPER:
    assert abs(dominant - 1 / (4 * tau_value)) < 5.0    # period of four samples (bin 1 Hz)
    assert np.abs(velocity_rest).max() < 5e-3 and np.abs(loop_log[rest, 3]).max() < 0.03
