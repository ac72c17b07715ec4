/* One sample of the ACUREX field PDE for a block of fields, as a fused loop over cells.
 *
 * The same scheme and the same floating-point operations, in the same order, as the array
 * program of workbench/physics/field_substeps.py: Strang splitting S(h/2) [A(h) S(h)]... A(h)
 * S(h/2) with A the flux-limited (van Leer) Lax-Wendroff advection and S the Crank-Nicolson
 * metal-fluid exchange and losses, coefficients frozen over the sub-step. Each field takes its
 * own number of sub-steps. Built with -ffp-contract=off and without -ffast-math, so that no
 * multiply-add is fused and no operation is reordered: a field's result is that of the array
 * program run on that field alone.
 *
 * Layout: the state is (field, loop, cell), C-contiguous; per-loop inputs are (field, loop).
 *
 * On x86-64 ELF targets the entry point is compiled three times (AVX-512, AVX2 and the
 * baseline SSE2) and the loader picks the widest the processor has: the vectoriser then packs
 * eight, four or two cells per instruction. Element-wise IEEE operations without fused
 * multiply-adds give the same bits at every width, so the choice changes the speed only.
 * FIELD_KERNEL_NO_CLONES builds the baseline alone (toolchains without ifunc support).
 */

#include <math.h>
#include <stddef.h>

#if defined(__GNUC__) && defined(__x86_64__) && defined(__ELF__) && !defined(FIELD_KERNEL_NO_CLONES)
#define SIMD_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#define INLINE static inline __attribute__((always_inline))
#else
#define SIMD_CLONES
#define INLINE static inline
#endif


/* Constants of the physics, formed in Python from FieldParameters (one source of truth). */
typedef struct {
    long n_active;       /* active (collector) cells per loop */
    long n_cells;        /* active + passive cells per loop */
    long n_loops;
    double rc0_af, rc1_af, rc2_af;  /* rho_f c_f(T) * A_f = rc0_af + rc1_af T + rc2_af T^2 */
    double hv0, hv1, hv2, hv3, hv4; /* Hv(T), Horner coefficients */
    double metal_capacity;          /* rho_m c_m A_m [J/(m K)] */
    double loss_slope;              /* G * 0.00249 */
    double aperture_width;          /* G [m] */
    double passive_decay_rate;      /* -2 Up [W/(m K)] */
    double t_min, t_max;            /* range of the property fits [deg C] */
    double series_decay_limit;      /* |decay| below which exp(x) - 1 is the Taylor series */
} field_constants;

static inline double clip(double x, double lo, double hi) {
    /* np.clip: a NaN passes through */
    return x < lo ? lo : (x > hi ? hi : x);
}

/* The Crank-Nicolson exchange step of half length half_tau on one loop (in place); loss
 * multiplies the loop's heat losses (1 exactly for the nominal losses, which leaves every
 * product unchanged). */
INLINE void exchange(const field_constants *k, double *restrict tf, double *restrict tm, double half_tau,
                     double kq, double absorbed, double tam, double loss) {
    const double g_factor = half_tau * kq;
    const double l_slope = half_tau * k->loss_slope;
    const double l_intercept = half_tau * (k->aperture_width * (-0.00249 * tam - 0.06133));
    const double absorbed_term = half_tau * absorbed;
    const double cm = k->metal_capacity;
    for (long j = 0; j < k->n_active; ++j) {
        const double t = clip(tf[j], k->t_min, k->t_max);
        double cf = t * k->rc2_af;
        cf += k->rc1_af;
        cf *= t;
        cf += k->rc0_af;
        double g = t * k->hv4;
        g += k->hv3; g *= t;
        g += k->hv2; g *= t;
        g += k->hv1; g *= t;
        g += k->hv0;
        g *= g_factor;
        double l = tm[j] * l_slope;
        l += l_intercept;
        l = l < 0.0 ? 0.0 : l;
        l *= loss;
        const double gd = (tf[j] - tm[j]) * g;
        double rho1 = (tam - tm[j]) * l;
        rho1 += gd;
        rho1 += absorbed_term;
        double a11 = l + g;
        a11 += cm;
        const double a22 = cf + g;
        double det = a11 * a22;
        det -= g * g;
        const double two_over_det = 2.0 / det;
        double d_metal = a22 * rho1;
        d_metal -= g * gd;
        d_metal *= two_over_det;
        tm[j] += d_metal;
        double d_fluid = g * rho1;
        d_fluid -= a11 * gd;
        d_fluid *= two_over_det;
        tf[j] += d_fluid;
    }
    if (k->passive_decay_rate < 0.0) { /* passive pipe: exact decay towards ambient at frozen rho c */
        double decay = k->passive_decay_rate * half_tau;
        decay *= loss;
        /* exp(x) - 1 by its Taylor series to x^7 where every cell's |x| = |decay| / rho c is
         * small enough for the remainder to be a fraction of a unit in the last place (as the
         * array program decides); expm1 otherwise */
        const int series = fabs(decay) < k->series_decay_limit;
        for (long j = k->n_active; j < k->n_cells; ++j) {
            const double tc = clip(tf[j], k->t_min, k->t_max);
            double cp = tc * k->rc2_af;
            cp += k->rc1_af;
            cp *= tc;
            cp += k->rc0_af;
            const double x = decay / cp;
            double share;
            if (series) {
                share = x * (1.0 / 5040.0);
                share += 1.0 / 720.0; share *= x;
                share += 1.0 / 120.0; share *= x;
                share += 1.0 / 24.0; share *= x;
                share += 1.0 / 6.0; share *= x;
                share += 0.5; share *= x;
                share += 1.0; share *= x;
            } else {
                share = expm1(x);
            }
            tf[j] += (tf[j] - tam) * share;
        }
    }
}

/* Flux-limited (van Leer) Lax-Wendroff step of one loop, inflow tin (in place); up, face: work. */
INLINE void advect(long n, double *restrict tf, double courant, double tin, double *restrict up,
                   double *restrict face) {
    up[0] = tf[0] - tin;
    for (long i = 1; i < n; ++i) up[i] = tf[i] - tf[i - 1];
    const double half_one_minus_c = 0.5 * (1.0 - courant);
    for (long i = 0; i < n - 1; ++i) {
        const double a0 = fabs(up[i]), a1 = fabs(up[i + 1]);
        double s = up[i] * a1;
        s += a0 * up[i + 1];
        double den = a0 + a1;
        den += 1e-300;
        s /= den;
        face[i] = s * half_one_minus_c + tf[i];
    }
    face[n - 1] = 0.0 * half_one_minus_c + tf[n - 1];
    tf[0] -= courant * (face[0] - tin);
    for (long i = 1; i < n; ++i) tf[i] -= (face[i] - face[i - 1]) * courant;
}

/* All sub-steps of one sample for fields [first, last) of the batch.
 *
 * tf (B, L, n_cells), tm (B, L, n_active): state, advanced in place.
 * courant, h, kq, absorbed, tin, tam: (B, L); loss: (B, L) or NULL; n_sub: (B,).
 * work: 2 * n_cells doubles.
 */
SIMD_CLONES void field_sample(const field_constants *k, long first, long last, double *tf, double *tm,
                  const double *courant, const long *n_sub, const double *h, const double *kq,
                  const double *absorbed, const double *tin, const double *tam, const double *loss,
                  double *work) {
    const long nl = k->n_loops, nc = k->n_cells, na = k->n_active;
    double *up = work, *face = work + nc;
    for (long b = first; b < last; ++b) {
        const long n = n_sub[b];
        for (long l = 0; l < nl; ++l) {
            const long q = b * nl + l;
            double *f = tf + q * nc, *m = tm + q * na;
            const double lf = loss ? loss[q] : 1.0;
            const double quarter = 0.25 * h[q], half = 0.5 * h[q];
            exchange(k, f, m, quarter, kq[q], absorbed[q], tam[q], lf);
            for (long i = 0; i < n; ++i) {
                advect(nc, f, courant[q], tin[q], up, face);
                exchange(k, f, m, i < n - 1 ? half : quarter, kq[q], absorbed[q], tam[q], lf);
            }
        }
    }
}
