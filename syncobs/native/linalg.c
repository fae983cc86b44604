/* Small dense linear algebra for the constants and the position jump (sizes n, m: a few). */
#include <math.h>

#include "core.h"

int so_lu_solve(int32_t s, double *A, double *B, int32_t ncol)
{
    int32_t col, row, k, piv;
    double scale = 0.0;
    for (k = 0; k < s * s; k++) scale = fmax(scale, fabs(A[k]));
    if (!(scale > 0.0)) return -1;
    for (col = 0; col < s; col++) {
        piv = col;
        for (row = col + 1; row < s; row++)
            if (fabs(A[row * s + col]) > fabs(A[piv * s + col])) piv = row;
        if (!(fabs(A[piv * s + col]) > 1e-14 * scale)) return -1;
        if (piv != col) {
            for (k = 0; k < s; k++) {
                double tmp = A[col * s + k];
                A[col * s + k] = A[piv * s + k];
                A[piv * s + k] = tmp;
            }
            for (k = 0; k < ncol; k++) {
                double tmp = B[col * ncol + k];
                B[col * ncol + k] = B[piv * ncol + k];
                B[piv * ncol + k] = tmp;
            }
        }
        for (row = col + 1; row < s; row++) {
            const double f = A[row * s + col] / A[col * s + col];
            if (f == 0.0) continue;
            for (k = col; k < s; k++) A[row * s + k] -= f * A[col * s + k];
            for (k = 0; k < ncol; k++) B[row * ncol + k] -= f * B[col * ncol + k];
        }
    }
    for (row = s - 1; row >= 0; row--) {
        for (k = 0; k < ncol; k++) {
            double acc = B[row * ncol + k];
            for (col = row + 1; col < s; col++) acc -= A[row * s + col] * B[col * ncol + k];
            B[row * ncol + k] = acc / A[row * s + row];
        }
    }
    return 0;
}

int so_cholesky(int32_t s, double *A, double tiny)
{
    int32_t i, j, k;
    double scale = 1.0;
    for (k = 0; k < s * s; k++) scale = fmax(scale, fabs(A[k]));
    for (j = 0; j < s; j++) {
        double diag = A[j * s + j];
        for (k = 0; k < j; k++) diag -= A[j * s + k] * A[j * s + k];
        if (!(diag > tiny * scale)) return -1;
        diag = sqrt(diag);
        A[j * s + j] = diag;
        for (i = j + 1; i < s; i++) {
            double acc = A[i * s + j];
            for (k = 0; k < j; k++) acc -= A[i * s + k] * A[j * s + k];
            A[i * s + j] = acc / diag;
        }
    }
    return 0;
}

void so_cholesky_solve(int32_t s, const double *L, double *B, int32_t ncol)
{
    int32_t i, k, col;
    for (col = 0; col < ncol; col++) {
        for (i = 0; i < s; i++) {
            double acc = B[i * ncol + col];
            for (k = 0; k < i; k++) acc -= L[i * s + k] * B[k * ncol + col];
            B[i * ncol + col] = acc / L[i * s + i];
        }
        for (i = s - 1; i >= 0; i--) {
            double acc = B[i * ncol + col];
            for (k = i + 1; k < s; k++) acc -= L[k * s + i] * B[k * ncol + col];
            B[i * ncol + col] = acc / L[i * s + i];
        }
    }
}

void so_symmetric_eigenvalues(int32_t s, const double *A, double *eig, double *work)
{
    /* cyclic Jacobi rotations on a copy of the symmetric part; eig unsorted */
    int32_t i, j, k, sweep;
    double *a = work;
    for (i = 0; i < s; i++)
        for (j = 0; j < s; j++) a[i * s + j] = 0.5 * (A[i * s + j] + A[j * s + i]);
    for (sweep = 0; sweep < 100; sweep++) {
        double off = 0.0, diag = 0.0;
        for (i = 0; i < s; i++) {
            diag += a[i * s + i] * a[i * s + i];
            for (j = i + 1; j < s; j++) off += a[i * s + j] * a[i * s + j];
        }
        if (off <= 1e-30 * diag || off == 0.0) break;
        for (i = 0; i < s; i++) {
            for (j = i + 1; j < s; j++) {
                const double apq = a[i * s + j];
                double theta, t, cs, sn;
                if (apq == 0.0) continue;
                theta = (a[j * s + j] - a[i * s + i]) / (2.0 * apq);
                t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                cs = 1.0 / sqrt(t * t + 1.0);
                sn = t * cs;
                for (k = 0; k < s; k++) {
                    const double aki = a[k * s + i], akj = a[k * s + j];
                    a[k * s + i] = cs * aki - sn * akj;
                    a[k * s + j] = sn * aki + cs * akj;
                }
                for (k = 0; k < s; k++) {
                    const double aik = a[i * s + k], ajk = a[j * s + k];
                    a[i * s + k] = cs * aik - sn * ajk;
                    a[j * s + k] = sn * aik + cs * ajk;
                }
            }
        }
    }
    for (i = 0; i < s; i++) eig[i] = a[i * s + i];
}
