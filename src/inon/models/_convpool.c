/* One layer of M_ego's conv nets for several seeds at once: conv 3x3 (padding 1, each seed its
 * own weights) then max-pool 3x3 stride 3 (padding 1), float32, one thread.
 *
 * Why not PyTorch's grouped conv + max_pool2d: with 4 -> 8 channels on 48 x 64 those run at a
 * few percent of this CPU's arithmetic rate, and their backward visits every conv output,
 * while only each pooling window's maximum receives a gradient. Here the forward keeps, per
 * pooled cell, which of its 9 window positions was the maximum (the first in row-major order,
 * as PyTorch's max_pool2d picks), and the backward visits only those positions.
 *
 * Layouts (all contiguous):
 *   x       (S or 1, N, C, H, W)   x_seed_stride = N*C*H*W, or 0 when every seed reads one x
 *   w       (S, O, C, 3, 3)        b (S, O)
 *   out     (S, N, O, Hp, Wp)      Hp = (H - 1) / 3 + 1, Wp = (W - 1) / 3 + 1
 *   argmax  (S, N, O, Hp, Wp)      int8: dy * 3 + dx of the window's maximum
 * Inputs must be finite (the RGB-D features are). Returns 0, or 1 when memory ran out.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define VW 8 /* conv output columns per vector */
typedef float v8 __attribute__((vector_size(32)));
typedef float v4 __attribute__((vector_size(16)));

static inline v8 load8(const float *p) { v8 v; memcpy(&v, p, sizeof v); return v; }
static inline void store8(float *p, v8 v) { memcpy(p, &v, sizeof v); }
static inline v4 load4(const float *p) { v4 v; memcpy(&v, p, sizeof v); return v; }
static inline void store4(float *p, v4 v) { memcpy(p, &v, sizeof v); }
static inline int pooled(int n) { return (n - 1) / 3 + 1; }

/* Copy one image (C, H, W) into the interior of a zeroed padded buffer (C, H + 2, W2). */
static void pad_image(const float *x, int C, int H, int W, int W2, float *xp) {
    for (int c = 0; c < C; c++)
        for (int y = 0; y < H; y++)
            memcpy(xp + ((size_t)c * (H + 2) + y + 1) * W2 + 1, x + ((size_t)c * H + y) * W,
                   sizeof(float) * W);
}

/* Conv rows [0, Hc) of one padded image for output channels o0 .. o0 + OB - 1 into y (OB
 * planes of Hc x Wr), OB channels x VW columns held in registers. wt: this seed's weights as
 * [c][ky][kx][o]. */
#define CONV_BLOCK(OB)                                                                         \
    static void conv_block_##OB(const float *xp, int C, int H2, int W2, int Hc, int Wr,        \
                                const float *wt, int O, int o0, const float *bias, float *y) { \
        for (int yy = 0; yy < Hc; yy++)                                                        \
            for (int x0 = 0; x0 < Wr; x0 += VW) {                                              \
                v8 acc[OB];                                                                    \
                for (int o = 0; o < OB; o++) acc[o] = (v8){0} + bias[o0 + o];                  \
                for (int c = 0; c < C; c++)                                                    \
                    for (int ky = 0; ky < 3; ky++) {                                           \
                        const float *row = xp + ((size_t)c * H2 + yy + ky) * W2 + x0;          \
                        for (int kx = 0; kx < 3; kx++) {                                       \
                            v8 in = load8(row + kx);                                           \
                            const float *wk = wt + ((c * 3 + ky) * 3 + kx) * O + o0;           \
                            for (int o = 0; o < OB; o++) acc[o] += wk[o] * in;                 \
                        }                                                                      \
                    }                                                                          \
                for (int o = 0; o < OB; o++) store8(y + ((size_t)o * Hc + yy) * Wr + x0, acc[o]); \
            }                                                                                  \
    }
CONV_BLOCK(8)
CONV_BLOCK(4)
CONV_BLOCK(2)
CONV_BLOCK(1)

int inon_convpool_forward(const float *x, int64_t x_seed_stride, const float *w, const float *b,
                          int S, int N, int C, int O, int H, int W, float *out, int8_t *argmax) {
    int Hp = pooled(H), Wp = pooled(W);
    int Hc = 3 * Hp - 1 < H ? 3 * Hp - 1 : H; /* the conv rows some window reads */
    int Wr = (W + VW - 1) / VW * VW;          /* conv row width in whole vectors */
    int W2 = Wr + 2, H2 = H + 2;              /* padded input (columns past W stay 0) */
    int GH = 3 * Hp, GW = 3 * Wp;             /* pooling grid: conv rows/cols -1 .. 3n - 2 */
    int wc = W < GW - 1 ? W : GW - 1;         /* conv columns some window reads */
    float *xp = calloc((size_t)C * H2 * W2, sizeof(float));
    float *grid = malloc(sizeof(float) * GH * GW);
    float *y = malloc(sizeof(float) * O * Hc * Wr);
    float *wt = malloc(sizeof(float) * O * C * 9);
    if (!xp || !grid || !y || !wt) {
        free(xp); free(grid); free(y); free(wt);
        return 1;
    }
    for (int i = 0; i < GH * GW; i++) grid[i] = -INFINITY; /* the pool's padding */
    for (int s = 0; s < S; s++) {
        const float *ws = w + (size_t)s * O * C * 9;
        for (int o = 0; o < O; o++)
            for (int k = 0; k < C * 9; k++) wt[k * O + o] = ws[o * C * 9 + k];
        const float *bs = b + (size_t)s * O;
        for (int n = 0; n < N; n++) {
            pad_image(x + s * x_seed_stride + (int64_t)n * C * H * W, C, H, W, W2, xp);
            int o0 = 0;
            for (; o0 + 8 <= O; o0 += 8) conv_block_8(xp, C, H2, W2, Hc, Wr, wt, O, o0, bs, y + (size_t)o0 * Hc * Wr);
            for (; o0 + 4 <= O; o0 += 4) conv_block_4(xp, C, H2, W2, Hc, Wr, wt, O, o0, bs, y + (size_t)o0 * Hc * Wr);
            for (; o0 + 2 <= O; o0 += 2) conv_block_2(xp, C, H2, W2, Hc, Wr, wt, O, o0, bs, y + (size_t)o0 * Hc * Wr);
            for (; o0 < O; o0++) conv_block_1(xp, C, H2, W2, Hc, Wr, wt, O, o0, bs, y + (size_t)o0 * Hc * Wr);
            for (int o = 0; o < O; o++) {
                const float *yo = y + (size_t)o * Hc * Wr;
                for (int yy = 0; yy < Hc && yy + 1 < GH; yy++)
                    memcpy(grid + (yy + 1) * GW + 1, yo + (size_t)yy * Wr, sizeof(float) * wc);
                int64_t base = (((int64_t)s * N + n) * O + o) * Hp * Wp;
                for (int i = 0; i < Hp; i++)
                    for (int j = 0; j < Wp; j++) {
                        float m = -INFINITY;
                        int code = 0;
                        for (int dy = 0; dy < 3; dy++) {
                            const float *row = grid + (3 * i + dy) * GW + 3 * j;
                            for (int dx = 0; dx < 3; dx++) {
                                float v = row[dx];
                                int better = -(v > m); /* all ones when v > m: no branch */
                                m = v > m ? v : m;
                                code ^= (code ^ (dy * 3 + dx)) & better;
                            }
                        }
                        out[base + i * Wp + j] = m;
                        argmax[base + i * Wp + j] = (int8_t)code;
                    }
            }
        }
    }
    free(xp); free(grid); free(y); free(wt);
    return 0;
}

/* grad (S, N, O, Hp, Wp) -> dw (S, O, C, 3, 3) and db (S, O), added to (the caller zeroes
 * them), and dx (S, N, C, H, W), overwritten; any of the three may be NULL. A patch row (3
 * taps) is one 4-lane vector whose lane 3 is padding (zero weight, result dropped). */
int inon_convpool_backward(const float *x, int64_t x_seed_stride, const float *w,
                           const float *grad, const int8_t *argmax, int S, int N, int C, int O,
                           int H, int W, float *dw, float *db, float *dx) {
    int Hp = pooled(H), Wp = pooled(W), P = Hp * Wp;
    int W2 = W + 3, H2 = H + 2; /* one spare column for lane 3 */
    float *xp = calloc((size_t)C * H2 * W2, sizeof(float));
    float *dxp = dx ? malloc(sizeof(float) * C * H2 * W2) : NULL;
    v4 *acc = malloc(sizeof(v4) * C * 3);
    v4 *w4 = malloc(sizeof(v4) * O * C * 3);
    int *cells = malloc(sizeof(int) * P);
    if (!xp || (dx && !dxp) || !acc || !w4 || !cells) {
        free(xp); free(dxp); free(acc); free(w4); free(cells);
        return 1;
    }
    for (int s = 0; s < S; s++) {
        const float *ws = w + (size_t)s * O * C * 9;
        for (int r = 0; r < O * C * 3; r++)
            w4[r] = (v4){ws[r * 3], ws[r * 3 + 1], ws[r * 3 + 2], 0.0f};
        for (int n = 0; n < N; n++) {
            if (dw) pad_image(x + s * x_seed_stride + (int64_t)n * C * H * W, C, H, W, W2, xp);
            if (dxp) memset(dxp, 0, sizeof(float) * C * H2 * W2);
            for (int o = 0; o < O; o++) {
                int64_t base = (((int64_t)s * N + n) * O + o) * P;
                const v4 *wo = w4 + (size_t)o * C * 3;
                float gsum = 0.0f;
                for (int r = 0; r < C * 3; r++) acc[r] = (v4){0};
                /* The cells with a gradient (the ReLU after the pool zeroes about half),
                 * listed without a branch: a per-cell branch mispredicts more than the work
                 * it saves. */
                int active = 0;
                for (int p = 0; p < P; p++) {
                    float g = grad[base + p];
                    cells[active] = p;
                    active += g != 0.0f;
                    gsum += g;
                }
                for (int k = 0; k < active; k++) {
                    int p = cells[k];
                    float g = grad[base + p];
                    int code = argmax[base + p], i = p / Wp, j = p - i * Wp;
                    /* the maximum's conv output position; its patch starts there in xp */
                    int yy = 3 * i + code / 3 - 1, xx = 3 * j + code % 3 - 1;
                    for (int c = 0; c < C; c++)
                        for (int ky = 0; ky < 3; ky++) {
                            size_t off = ((size_t)c * H2 + yy + ky) * W2 + xx;
                            if (dw) acc[c * 3 + ky] += g * load4(xp + off);
                            if (dxp) store4(dxp + off, load4(dxp + off) + g * wo[c * 3 + ky]);
                        }
                }
                if (dw) {
                    float *dwo = dw + ((int64_t)s * O + o) * C * 9;
                    for (int r = 0; r < C * 3; r++) {
                        dwo[r * 3] += acc[r][0];
                        dwo[r * 3 + 1] += acc[r][1];
                        dwo[r * 3 + 2] += acc[r][2];
                    }
                }
                if (db) db[(size_t)s * O + o] += gsum;
            }
            if (dxp) {
                float *dxn = dx + ((int64_t)s * N + n) * C * H * W;
                for (int c = 0; c < C; c++)
                    for (int yy = 0; yy < H; yy++)
                        memcpy(dxn + ((size_t)c * H + yy) * W,
                               dxp + ((size_t)c * H2 + yy + 1) * W2 + 1, sizeof(float) * W);
            }
        }
    }
    free(xp); free(dxp); free(acc); free(w4); free(cells);
    return 0;
}
