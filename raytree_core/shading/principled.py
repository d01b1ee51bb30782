"""The Principled BSDF's specular lobes for the calibrated model (calibrated.py), as Cycles
evaluates them for direct light (blender/blender, intern/cycles/kernel/closure/bsdf_microfacet.h,
bsdf_util.h, bsdf_principled_diffuse.h, kernel/svm/closure.h).

A material's optional ``principled`` key (docs/cycles.md) carries what the exporter read:

* ``version`` 2 (Blender 4.0+, Principled v2): a dielectric specular layer of weight
  ``specular`` over the diffuse base, Fresnel ``F = mix(f0, 1, s)`` with
  ``s = saturate((F_real(V.H, eta) - F0(eta)) / (1 - F0(eta)))`` (generalized Schlick with a
  negative exponent), a metal lobe of weight ``metallic`` with the F82-tint Fresnel, Smith G
  height-correlated, ``G = 1 / (1 + Lambda(V) + Lambda(L))``; with ``multiscatter`` (Multiscatter
  GGX, the default) each lobe times ``1 + Fms (1 - E) / E`` (``microfacet_ggx_preserve_energy``),
  and the diffuse base times ``1 - max(darkening x mix(f0, 1, s_albedo))``
  (``closure_layering_weight``).
* ``version`` 1 (Blender 3.x, Principled v1): one GGX lobe of weight ``specular`` with
  ``F = cspec0 (1 - FH) + FH``, ``FH = (F_real(L.H, eta) - F0) / (1 - F0)``
  (``interpolate_fresnel_color``), Smith G separable, ``G1(V) G1(L)``; the diffuse base is
  Burley's "principled diffuse" (``bsdf_principled_diffuse.h``, components FULL); nothing is
  layered.

Cycles reads E, E_avg and s_albedo from precomputed tables (``scene/shader.tables``); here they
are recomputed from their definitions by a fixed quadrature (``_lobe_tables``) once per material
when the model is built: E(mu) the albedo of the GGX lobe with F = 1, E_avg = 2 int E(mu) mu dmu,
s_albedo(mu) the mean of s over the visible normals, 0 for those whose reflection falls below
the horizon (this reading of the table's definition gives 0.0647 where Cycles' table reads
0.0639 at roughness 0.5, mu 0.4, IOR 1.5; E(mu = 1) at roughness 0.5 is 0.9155 against the
table's 0.9153, E_avg at roughness 1 0.40912 against 0.40914).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

# Cycles skips the evaluation of a sharp lobe: alpha_x alpha_y <= 5e-7 (4.0+), <= 1e-7 (3.x).
SHARP_ALPHA2 = {2: 5e-7, 1: 1e-7}
# The quadrature of the tables: half vectors drawn from D(h) cos(theta_h) on a midpoint grid,
# and the view cosines mu at which the tables are kept (linear interpolation between, as Cycles'
# lookup_table_read does between its 32 entries).
N_U, N_PHI, N_MU = 128, 64, 65


def ggx_d(alpha2, cos_nh):
    """GGX's normal distribution, ``bsdf_D``: alpha^2 / (pi (1 + (alpha^2 - 1) cos^2)^2)."""
    c2 = np.minimum(cos_nh * cos_nh, 1.0)
    return alpha2 / (np.pi * ((1.0 - c2) + alpha2 * c2) ** 2)


def ggx_lambda(alpha2, cos_n):
    """Smith's Lambda for GGX, ``bsdf_lambda``: (sqrt(1 + alpha^2 tan^2) - 1) / 2."""
    c2 = np.maximum(cos_n * cos_n, 1e-300)
    return 0.5 * (np.sqrt(1.0 + alpha2 * np.maximum(1.0 / c2 - 1.0, 0.0)) - 1.0)


def fresnel_dielectric(cos_i: np.ndarray, eta_ratio: np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance of a dielectric interface.

    Cycles' ``fresnel_dielectric_cos(cosi, eta)`` (kernel/closure/bsdf_util.h), with
    ``eta_ratio`` = n_transmitted / n_incident (the ior when entering, 1/ior when leaving):
    g^2 = eta^2 - 1 + c^2; F = 1/2 ((g - c)/(g + c))^2 (1 + ((c(g + c) - 1)/(c(g - c) + 1))^2),
    and F = 1 where g^2 <= 0 (total internal reflection).
    """
    c = np.abs(cos_i)
    g2 = eta_ratio * eta_ratio - 1.0 + c * c
    tir = g2 <= 0
    g = np.sqrt(np.where(tir, 1.0, g2))
    with np.errstate(divide="ignore", invalid="ignore"):
        A = (g - c) / (g + c)
        B = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
        F = 0.5 * A * A * (1.0 + B * B)
    return np.where(tir, 1.0, np.clip(np.nan_to_num(F, nan=1.0), 0.0, 1.0))


def f0_from_ior(eta):
    return ((eta - 1.0) / (eta + 1.0)) ** 2


def _s_real(cos_hi, eta):
    """The interpolation factor of Principled v2's Fresnel between f0 and 1."""
    f0r = f0_from_ior(eta)
    fr = fresnel_dielectric(cos_hi, np.broadcast_to(eta, np.shape(cos_hi)))
    return np.clip((fr - f0r) / (1.0 - f0r), 0.0, 1.0)


@lru_cache(maxsize=256)
def _lobe_tables(alpha: float, eta: float):
    """(E(mu), s_albedo(mu), E_avg) at the N_MU cosines linspace(0, 1) (the module's doc)."""
    a2 = alpha * alpha
    u = (np.arange(N_U) + 0.5) / N_U
    phi = (np.arange(N_PHI) + 0.5) / N_PHI * np.pi  # symmetric about the plane of incidence
    tan_t = alpha * np.sqrt(u / (1.0 - u))  # D(h) cos(theta_h) sampling (Walter et al. 2007)
    cos_t = 1.0 / np.sqrt(1.0 + tan_t * tan_t)
    sin_t = tan_t * cos_t
    hx = (sin_t[:, None] * np.cos(phi)[None, :]).ravel()
    hz = np.repeat(cos_t, N_PHI)
    mu = np.maximum(np.linspace(0.0, 1.0, N_MU), 1e-4)[:, None]
    vx = np.sqrt(1.0 - mu * mu)
    i_h = vx * hx + mu * hz  # V.H, V = (sin, 0, mu)
    o_z = 2.0 * i_h * hz - mu  # the reflected direction's cosine
    valid = (i_h > 0) & (o_z > 0)
    g2 = 1.0 / (1.0 + ggx_lambda(a2, mu) + ggx_lambda(a2, np.where(valid, o_z, 1.0)))
    # VNDF weight over the D cos sampling; a reflection below the horizon counts as s = 0.
    w = np.where(i_h > 0, i_h / hz, 0.0)
    E = np.mean(np.where(valid, w * g2, 0.0), axis=1) / mu[:, 0]
    s_h = np.where(valid, _s_real(np.where(valid, i_h, 1.0), eta), 0.0)
    s = np.sum(w * s_h, axis=1) / np.maximum(w.sum(1), 1e-300)
    grid = np.linspace(0.0, 1.0, N_MU)
    f = E * grid
    E_avg = 2.0 * float(np.sum((f[1:] + f[:-1]) * np.diff(grid)) / 2.0)  # trapezoids
    # E is kept off 0 at grazing mu: the energy gain divides by it.
    return np.clip(E, 1e-3, 1.0), s, float(E_avg)


@dataclass
class Lobes:
    """Per-material arrays of the ``principled`` keys (rows of materials without one: 0)."""

    version: np.ndarray  # (M,) 0 (none), 1 or 2
    alpha2: np.ndarray  # (M,) (roughness^2)^2
    specular: np.ndarray  # (M,) weight of the dielectric layer (v1: of the one lobe)
    f0: np.ndarray  # (M, 3)
    eta: np.ndarray  # (M,)
    metallic: np.ndarray  # (M,) weight of the v2 metal lobe
    metal_f0: np.ndarray  # (M, 3)
    metal_b: np.ndarray  # (M, 3) F82-tint's B
    roughness: np.ndarray  # (M,) for Burley's diffuse (v1)
    energy: np.ndarray  # (M, N_MU) E(mu), 1 without multiscatter
    single: np.ndarray  # (M, N_MU) E(mu) always (the single-scatter lobe's albedo)
    s_albedo: np.ndarray  # (M, N_MU)
    e_avg: np.ndarray  # (M,)
    multiscatter: np.ndarray  # (M,) bool

    def rows(self, mat):
        return self.version[mat] > 0


def f82_b(f0, f82):
    """``fresnel_f82tint_B``: the F82-tint's B from F0 and the tint at ~82 degrees."""
    f = 6.0 / 7.0
    f5 = f**5
    return (f0 + (1.0 - f0) * f5) * (7.0 / (f5 * f)) * (1.0 - f82)


def f82_fresnel(cos_hi, f0, b):
    """``fresnel_f82``: Schlick's term minus B cos (1 - cos)^6, saturated."""
    m = np.clip(1.0 - cos_hi, 0.0, 1.0)[:, None]
    m5 = m**5
    return np.clip(f0 + (1.0 - f0) * m5 - b * cos_hi[:, None] * m5 * m, 0.0, 1.0)


def build(materials) -> Lobes | None:
    """The lobes of every material with a ``principled`` key; None when none has one."""
    entries = getattr(materials, "principled", None)
    if not entries or not any(entries):
        return None
    M = len(entries)

    def zeros(*shape):
        return np.zeros((M, *shape))

    tables = (M, N_MU)
    lb = Lobes(
        version=np.zeros(M, dtype=np.int64),
        alpha2=zeros(),
        specular=zeros(),
        f0=zeros(3),
        eta=np.ones(M),
        metallic=zeros(),
        metal_f0=zeros(3),
        metal_b=zeros(3),
        roughness=zeros(),
        energy=np.ones(tables),
        single=np.ones(tables),
        s_albedo=np.zeros(tables),
        e_avg=np.ones(M),
        multiscatter=np.zeros(M, dtype=bool),
    )
    for i, p in enumerate(entries):
        if p is None:
            continue
        alpha = min(max(p["roughness"], 0.0), 1.0) ** 2
        lb.version[i], lb.alpha2[i], lb.roughness[i] = p["version"], alpha * alpha, p["roughness"]
        lb.specular[i], lb.f0[i], lb.eta[i] = p["specular"], p["f0"], p["ior"]
        lb.metallic[i], lb.metal_f0[i] = p.get("metallic", 0.0), p.get("metal_f0", [0.0] * 3)
        lb.metal_b[i] = f82_b(lb.metal_f0[i], np.asarray(p.get("metal_f82", [1.0] * 3)))
        lb.multiscatter[i] = bool(p.get("multiscatter", False))
        E, s, e_avg = _lobe_tables(alpha, float(p["ior"]))
        lb.s_albedo[i], lb.single[i] = s, E
        if lb.multiscatter[i]:
            lb.energy[i], lb.e_avg[i] = E, e_avg
    return lb


def _table(table, mat, mu):
    """Linear interpolation of per-material tables at each hit's mu (Cycles' lookup_table_read)."""
    x = np.clip(mu, 0.0, 1.0) * (N_MU - 1)
    i0 = np.minimum(x.astype(np.int64), N_MU - 2)
    t = x - i0
    return table[mat, i0] * (1.0 - t) + table[mat, i0 + 1] * t


def _energy_gain(E, e_avg, fss):
    """``microfacet_ggx_preserve_energy``: energy_scale x darkening = 1 + Fms (1 - E) / E."""
    fms = fss * e_avg[:, None] / (1.0 - fss * (1.0 - e_avg[:, None]))
    return 1.0 + fms * ((1.0 - E) / E)[:, None]


def _dielectric_fss(lb, mat):
    """Fss of the v2 dielectric layer: mix(f0, 1, s) at Kulla and Conty's fit of the real
    dielectric's average Fresnel, ``(eta - 1) / (4.08567 + 1.00071 eta)`` (eta >= 1)."""
    eta = lb.eta[mat]
    real_fss = np.where(
        eta < 1.0,
        0.997118 + eta * (0.1014 - eta * (0.965241 + eta * 0.130607)),
        (eta - 1.0) / (4.08567 + 1.00071 * eta),
    )
    f0r = f0_from_ior(eta)
    s = np.clip((real_fss - f0r) / np.where(f0r < 1, 1.0 - f0r, 1.0), 0.0, 1.0)[:, None]
    f0 = lb.f0[mat]
    return f0 + (1.0 - f0) * s


def diffuse_layer(lb, mat, mu):
    """(n,) the factor of the diffuse base under v2's specular layer: 1 - max over channels of
    darkening x mix(f0, 1, s_albedo(mu)) (``closure_layering_weight``); 1 for other rows."""
    f0 = lb.f0[mat]
    s = _table(lb.s_albedo, mat, mu)[:, None]
    albedo = f0 + (1.0 - f0) * s
    E = _table(lb.energy, mat, mu)
    gain = _energy_gain(E, lb.e_avg[mat], _dielectric_fss(lb, mat))
    darkening = gain * E[:, None]  # energy_scale is 1 / E
    # Cycles divides the layer's albedo by its weight: only darkening x mix(f0, 1, s) is left.
    layer = np.clip(1.0 - np.max(darkening * albedo, axis=1), 0.0, 1.0)
    return np.where((lb.version[mat] == 2) & (lb.specular[mat] > 0), layer, 1.0)


def _burley(lb, mat, n_dot_v, n_dot_l, l_dot_v):
    """Burley's "principled diffuse" of Principled v1 relative to Lambert's (FULL components):
    (1 - FV / 2)(1 - FL / 2) + R (FL + FV + FL FV (R - 1)), R = roughness (L.V + 1)."""
    fv = np.clip(1.0 - n_dot_v, 0.0, 1.0) ** 5
    fl = np.clip(1.0 - n_dot_l, 0.0, 1.0) ** 5
    rr = lb.roughness[mat] * (l_dot_v + 1.0)
    return (1.0 - 0.5 * fv) * (1.0 - 0.5 * fl) + rr * (fl + fv + fl * fv * (rr - 1.0))


def _v1_lobe(lb, mat, cos_hi, g_sep):
    """Principled v1's F (``interpolate_fresnel_color``) times its separable G."""
    eta = lb.eta[mat]
    f0 = f0_from_ior(eta)
    fh = ((fresnel_dielectric(cos_hi, eta) - f0) / (1.0 - f0))[:, None]
    F = lb.f0[mat] * (1.0 - fh) + fh
    return lb.specular[mat][:, None] * F * g_sep[:, None]


def _v2_lobes(lb, mat, cos_hi, g2, mu, metal=True):
    """Principled v2's dielectric layer and (``metal``) metal lobe, Fresnel times G times their
    weights and (multiscatter) energy gains."""
    eta = lb.eta[mat]
    f0 = lb.f0[mat]
    s = _s_real(cos_hi, eta)[:, None]
    spec = (f0 + (1.0 - f0) * s) * lb.specular[mat][:, None]
    share = lb.metallic[mat][:, None] if metal else np.zeros((len(mat), 1))
    metal = f82_fresnel(cos_hi, lb.metal_f0[mat], lb.metal_b[mat]) * share
    if np.any(lb.multiscatter[mat]):
        E, e_avg = _table(lb.energy, mat, mu), lb.e_avg[mat]
        # Rows without multiscatter have E = 1, a gain of exactly 1.
        spec = spec * _energy_gain(E, e_avg, _dielectric_fss(lb, mat))
        m_f0, m_b = lb.metal_f0[mat], lb.metal_b[mat]
        fss_metal = np.clip(m_f0 + (1.0 - m_f0) / 21.0 - m_b / 126.0, 0.0, 1.0)
        metal = metal * _energy_gain(E, e_avg, fss_metal)
    return (spec + metal) * g2[:, None]


def reflected(lb, mat, N, V, L, n_dot_l):
    """(n, 3) f(V, L) cos(theta_L) of the Principled rows' specular lobes (0 elsewhere) and
    (n,) the factor of their diffuse base (v2: 1, layered separately; v1: Burley / Lambert):
    what a light of unit irradiance-per-cosine (I / r^2) adds, ``bsdf_microfacet_eval``:
    F D G / (4 cos_V)."""
    version = lb.version[mat]
    mu = np.clip(np.einsum("ij,ij->i", N, V), 1e-6, 1.0)
    out = np.zeros((len(mat), 3))
    sharp = lb.alpha2[mat] <= np.where(version == 1, SHARP_ALPHA2[1], SHARP_ALPHA2[2])
    for v in (2, 1):
        rows = np.nonzero((version == v) & ~sharp)[0]
        if len(rows) == 0:
            continue
        m, c, nl = mat[rows], mu[rows], np.clip(n_dot_l[rows], 1e-6, 1.0)
        Hs = V[rows] + L[rows]
        H = Hs / np.maximum(np.linalg.norm(Hs, axis=1), 1e-300)[:, None]
        cos_hi = np.clip(np.einsum("ij,ij->i", V[rows], H), 0.0, 1.0)
        a2 = lb.alpha2[m]
        lam_v, lam_l = ggx_lambda(a2, c), ggx_lambda(a2, nl)
        D = ggx_d(a2, np.einsum("ij,ij->i", N[rows], H))
        if v == 2:
            f_g = _v2_lobes(lb, m, cos_hi, 1.0 / (1.0 + lam_v + lam_l), c)
        else:
            f_g = _v1_lobe(lb, m, cos_hi, 1.0 / ((1.0 + lam_v) * (1.0 + lam_l)))
        out[rows] = f_g * (D / (4.0 * c))[:, None]
    l_dot_v = np.einsum("ij,ij->i", L, V)
    diffuse = np.where(version == 1, _burley(lb, mat, mu, n_dot_l, l_dot_v), 1.0)
    return out, diffuse


def mirror_weight(lb, mat, mu):
    """(n, 3) the weight of the reflected child of the Principled rows (0 elsewhere), the
    dielectric layer's share of the light it reflects from other objects. Sharp lobes
    (roughness 0, which Cycles samples as a perfect reflection and never evaluates for a light):
    its Fresnel at H = N times its weight, exact. Rough lobes: an approximation, the layer's
    albedo at mu (v2: the one Cycles layers with, darkening x mix(f0, 1, s_albedo); v1: its
    Fresnel at H = N times E(mu)) sent along the mirror direction instead of over the lobe.
    Metals keep the ``mirror`` key's weight (the exporter's metallic x base colour); v1's one
    lobe mixes the metal into cspec0, so its weight is taken times (1 - metallic)."""
    version = lb.version[mat]
    sharp = lb.alpha2[mat] <= np.where(version == 1, SHARP_ALPHA2[1], SHARP_ALPHA2[2])
    out = np.zeros((len(mat), 3))
    for v in (1, 2):
        rows = np.nonzero(version == v)[0]
        if len(rows) == 0:
            continue
        m, c, sh = mat[rows], mu[rows], sharp[rows]
        E = np.where(sh, 1.0, _table(lb.single, m, c))
        if v == 2:
            w = _v2_lobes(lb, m, c, np.ones(len(rows)), c, metal=False)
            f0 = lb.f0[m]
            albedo = f0 + (1.0 - f0) * _table(lb.s_albedo, m, c)[:, None]
            ms = lb.multiscatter[m][:, None]
            kept = np.where(ms, _energy_gain(E, lb.e_avg[m], _dielectric_fss(lb, m)), 1.0)
            rough = albedo * lb.specular[m][:, None] * kept * E[:, None]
            out[rows] = np.where(sh[:, None], w, rough)
        else:
            w = _v1_lobe(lb, m, c, np.ones(len(rows))) * (1.0 - lb.metallic[m])[:, None]
            out[rows] = w * E[:, None]
    return out
