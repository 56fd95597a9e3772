#!/usr/bin/env bash
# Two facts about the machine that pass 2's speed rests on, measured with
# small C programs (gcc, x86-64 with AVX-512F for the second):
#
#   tools/dev/probe-vm.sh
#
# 1. Memory bandwidth of a read-modify-write sweep over 2 GiB (the way
#    splats update tile accumulators, but in order), one thread then two,
#    on memory written beforehand (first touches are not timed).
# 2. Whether a 16-lane (zmm) multiply runs as fast as an 8-lane (ymm) one:
#    eight independent chains of each, so that the rate is the units'.
#
# Prints one line each. Memory: 2 GiB.
set -euo pipefail
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cat > "$tmp/bw.c" <<'C'
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + t.tv_nsec * 1e-9; }
static size_t n; static float *buf;
static void *rmw(void *arg) {
    float *a = buf + (long)arg * (n / 2);
    for (int r = 0; r < 3; r++) for (size_t i = 0; i < n / 2; i++) a[i] += 1.0f;
    return 0;
}
int main(void) {
    n = (size_t)1 << 29; buf = malloc(n * 4); if (!buf) return 1;
    memset(buf, 1, n * 4);
    for (int th = 1; th <= 2; th++) {
        double t = now();
        if (th == 2) { pthread_t p[2]; for (long i = 0; i < 2; i++) pthread_create(&p[i], 0, rmw, (void *)i); for (int i = 0; i < 2; i++) pthread_join(p[i], 0); }
        else { rmw((void *)0); rmw((void *)1); }
        printf("read-modify-write over 2 GiB, %d thread%s: %.1f GB/s (reads and writes)\n", th, th > 1 ? "s" : "", 3.0 * n * 4 * 2 / (now() - t) / 1e9);
    }
    return buf[12345] > 0 ? 0 : 1;
}
C
cat > "$tmp/lanes.c" <<'C'
#include <immintrin.h>
#include <stdio.h>
#include <time.h>
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + t.tv_nsec * 1e-9; }
volatile float one = 1.0f;
#define EIGHT(op, x, m) x##0 = op(x##0, m); x##1 = op(x##1, m); x##2 = op(x##2, m); x##3 = op(x##3, m); \
    x##4 = op(x##4, m); x##5 = op(x##5, m); x##6 = op(x##6, m); x##7 = op(x##7, m);
int main(void) {
    long n = 200000000;
    __m256 m = _mm256_set1_ps(one), a0 = _mm256_set1_ps(1.5f), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0, a6 = a0, a7 = a0;
    __m512 k = _mm512_set1_ps(one), b0 = _mm512_set1_ps(1.5f), b1 = b0, b2 = b0, b3 = b0, b4 = b0, b5 = b0, b6 = b0, b7 = b0;
    double t = now();
    for (long i = 0; i < n; i++) { EIGHT(_mm256_mul_ps, a, m) }
    double y = now() - t; t = now();
    for (long i = 0; i < n; i++) { EIGHT(_mm512_mul_ps, b, k) }
    double z = now() - t;
    float o[16];
    _mm256_storeu_ps(o, _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(a0, a1), _mm256_add_ps(a2, a3)), _mm256_add_ps(_mm256_add_ps(a4, a5), _mm256_add_ps(a6, a7))));
    float x = o[0];
    _mm512_storeu_ps(o, _mm512_add_ps(_mm512_add_ps(_mm512_add_ps(b0, b1), _mm512_add_ps(b2, b3)), _mm512_add_ps(_mm512_add_ps(b4, b5), _mm512_add_ps(b6, b7))));
    printf("8 independent multiplies: %.2f ns with ymm (8 lanes), %.2f ns with zmm (16 lanes) [%g]\n", y / n * 1e9, z / n * 1e9, x + o[0]);
    return 0;
}
C
gcc -O3 -march=native -pthread "$tmp/bw.c" -o "$tmp/bw"
"$tmp/bw"
if grep -qw avx512f /proc/cpuinfo; then
    gcc -O2 -mavx512f "$tmp/lanes.c" -o "$tmp/lanes"
    "$tmp/lanes"
else
    echo "no AVX-512F: the lane comparison does not apply"
fi
