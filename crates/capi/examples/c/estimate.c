/*
 * estimate.c: spacecraft rates from GyroWheel telemetry through the C interface
 * (gyrowheel.h), the C counterpart of `cargo xtask estimate`.
 *
 *   estimate [--mode columns|rows|single] MODEL.ron TELEMETRY.csv OUT.csv
 *   estimate_embedded [--mode ...] TELEMETRY.csv OUT.csv
 *
 * The first loads a model file of either kind at run time; the second (built with
 * -DGW_EMBEDDED and the C source that embed_model_c generates) uses the model compiled
 * into the program, as flight code without a file system would.
 *
 * TELEMETRY.csv has a header naming the columns phi_x, phi_y (rad), omega_s (rad/s),
 * i_x, i_y (A), in any order, other columns ignored (RFC 4180 quoting is understood;
 * a quoted field may not span lines). OUT.csv gets omega_cx, omega_cy (rad/s, %.17g:
 * every double round-trips), in_envelope (true/false) and flags (GW_FLAG_* bits), one
 * row per telemetry row. Errors name the file, line and column; the exit status is
 * then 1 and no output file is left.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gyrowheel.h"

#ifdef GW_EMBEDDED
/* from the generated model_data.c: a GwPaperParams or a GwCoupledParams */
extern const int32_t gw_embedded_model_kind;
#if GW_EMBEDDED == 2
extern const GwCoupledParams gw_embedded_model;
#else
extern const GwPaperParams gw_embedded_model;
#endif
#endif

enum { N_IN = 5 };
static const char *const IN_NAMES[N_IN] = {"phi_x", "phi_y", "omega_s", "i_x", "i_y"};

typedef struct {
    double *v[N_IN];
    size_t n, cap;
} Columns;

static void die(const char *fmt, const char *a, long line, const char *b) {
    fprintf(stderr, "estimate: ");
    fprintf(stderr, fmt, a, line, b);
    fprintf(stderr, "\n");
    exit(1);
}

/* Splits one CSV line in place into at most `max` fields; returns the count or -1 on
 * a bad quote. */
static int split(char *line, char **fields, int max) {
    int n = 0;
    char *p = line;
    for (;;) {
        if (n == max) return n + 1;
        char *out = p;
        fields[n++] = p;
        if (*p == '"') {
            char *q = p + 1;
            for (;;) {
                if (*q == '\0') return -1;
                if (*q == '"') {
                    if (q[1] == '"') {
                        *out++ = '"';
                        q += 2;
                        continue;
                    }
                    q++;
                    break;
                }
                *out++ = *q++;
            }
            if (*q != ',' && *q != '\0') return -1;
            char end = *q;
            *out = '\0';
            if (end == '\0') return n;
            p = q + 1;
        } else {
            char *c = strchr(p, ',');
            if (c == NULL) return n;
            *c = '\0';
            p = c + 1;
        }
    }
}

static void chomp(char *s) {
    size_t k = strlen(s);
    while (k > 0 && (s[k - 1] == '\n' || s[k - 1] == '\r')) s[--k] = '\0';
}

static void read_telemetry(const char *path, Columns *c) {
    FILE *f = fopen(path, "r");
    if (f == NULL) die("%s: cannot read: %s%s", path, 0, strerror(errno));
    static char line[1 << 16];
    enum { MAX_FIELDS = 256 };
    char *fields[MAX_FIELDS + 1];
    int idx[N_IN];
    long lineno = 1;
    if (fgets(line, sizeof line, f) == NULL) die("%s: line %ld: no header%s", path, 1, "");
    chomp(line);
    int nf = split(line, fields, MAX_FIELDS);
    if (nf < 0 || nf > MAX_FIELDS) die("%s: line %ld: bad header%s", path, 1, "");
    for (int k = 0; k < N_IN; k++) {
        idx[k] = -1;
        for (int j = 0; j < nf; j++)
            if (strcmp(fields[j], IN_NAMES[k]) == 0) {
                if (idx[k] >= 0) die("%s: line %ld: duplicated column `%s`", path, 1, IN_NAMES[k]);
                idx[k] = j;
            }
        if (idx[k] < 0) die("%s: line %ld: missing column `%s`", path, 1, IN_NAMES[k]);
    }
    memset(c, 0, sizeof *c);
    while (fgets(line, sizeof line, f) != NULL) {
        lineno++;
        if (strchr(line, '\n') == NULL && !feof(f)) die("%s: line %ld: longer than the buffer%s", path, lineno, "");
        chomp(line);
        if (line[0] == '\0') continue;
        int m = split(line, fields, MAX_FIELDS);
        if (m != nf) die("%s: line %ld: wrong number of fields%s", path, lineno, "");
        if (c->n == c->cap) {
            c->cap = c->cap ? 2 * c->cap : 1024;
            for (int k = 0; k < N_IN; k++) {
                double *v = realloc(c->v[k], c->cap * sizeof(double));
                if (v == NULL) die("%s: line %ld: out of memory%s", path, lineno, "");
                c->v[k] = v;
            }
        }
        for (int k = 0; k < N_IN; k++) {
            const char *s = fields[idx[k]];
            char *end = NULL;
            errno = 0;
            double x = strtod(s, &end);
            if (end == s || *end != '\0' || !isfinite(x)) {
                fprintf(stderr, "estimate: %s: line %ld, column %d `%s`: not a finite number: `%s`\n",
                        path, lineno, idx[k] + 1, IN_NAMES[k], s);
                exit(1);
            }
            c->v[k][c->n] = x;
        }
        c->n++;
    }
    fclose(f);
    if (c->n == 0) die("%s: no data rows%s%s", path, 0, "");
}

/* The estimator of either kind behind one interface. */
typedef struct {
    int32_t kind;
    GwPaperEstimator *paper;
    GwCoupledEstimator *coupled;
} Estimator;

static int est_columns(const Estimator *e, const GwColumnsIn *in, const GwColumnsOut *out, size_t n) {
    return e->kind == GW_KIND_PAPER ? gw_paper_estimate_columns(e->paper, in, out, n)
                                    : gw_coupled_estimate_columns(e->coupled, in, out, n);
}
static int est_rows(const Estimator *e, const GwTelemetry *in, GwRate *out, size_t n) {
    return e->kind == GW_KIND_PAPER ? gw_paper_estimate_rows(e->paper, in, out, n)
                                    : gw_coupled_estimate_rows(e->coupled, in, out, n);
}
static int est_one(const Estimator *e, const GwTelemetry *in, GwRate *out) {
    return e->kind == GW_KIND_PAPER ? gw_paper_estimate(e->paper, in, out)
                                    : gw_coupled_estimate(e->coupled, in, out);
}

static void *alloc_object(size_t size) {
    /* the objects need GW_ESTIMATOR_ALIGN-byte alignment; size is a multiple of it */
    void *p = aligned_alloc(GW_ESTIMATOR_ALIGN, size);
    if (p == NULL) die("%s%ld%s", "out of memory", 0, "");
    return p;
}

static void check(int rc, const char *what, const char *err) {
    if (rc != GW_OK) {
        fprintf(stderr, "estimate: %s: %s (code %d: %s)\n", what, err[0] ? err : "", rc, gw_error_message(rc));
        exit(1);
    }
}

int main(int argc, char **argv) {
    const char *mode = "columns";
    int a = 1;
    if (argc > 2 && strcmp(argv[1], "--mode") == 0) {
        mode = argv[2];
        a = 3;
    }
#ifdef GW_EMBEDDED
    const int n_args = 2;
    const char *usage = "usage: estimate_embedded [--mode columns|rows|single] TELEMETRY.csv OUT.csv";
#else
    const int n_args = 3;
    const char *usage = "usage: estimate [--mode columns|rows|single] MODEL.ron TELEMETRY.csv OUT.csv";
#endif
    if (argc - a != n_args || (strcmp(mode, "columns") && strcmp(mode, "rows") && strcmp(mode, "single"))) {
        fprintf(stderr, "%s\n", usage);
        return 2;
    }
    char err[512] = "";
    Estimator e = {0, NULL, NULL};
#ifdef GW_EMBEDDED
    e.kind = gw_embedded_model_kind;
#if GW_EMBEDDED == 2
    e.coupled = alloc_object(sizeof(GwCoupledEstimator));
    check(gw_coupled_init(e.coupled, &gw_embedded_model, err, sizeof err), "embedded model", err);
#else
    e.paper = alloc_object(sizeof(GwPaperEstimator));
    check(gw_paper_init(e.paper, &gw_embedded_model, err, sizeof err), "embedded model", err);
#endif
#else
    const char *model = argv[a++];
    check(gw_model_kind(model, &e.kind, err, sizeof err), model, err);
    if (e.kind == GW_KIND_PAPER) {
        e.paper = alloc_object(sizeof(GwPaperEstimator));
        check(gw_paper_load(e.paper, model, err, sizeof err), model, err);
    } else {
        e.coupled = alloc_object(sizeof(GwCoupledEstimator));
        check(gw_coupled_load(e.coupled, model, err, sizeof err), model, err);
    }
#endif
    const char *tel_path = argv[a++];
    const char *out_path = argv[a];

    Columns c;
    read_telemetry(tel_path, &c);
    size_t n = c.n;
    double *cx = malloc(n * sizeof(double)), *cy = malloc(n * sizeof(double));
    uint8_t *flags = malloc(n);
    if (cx == NULL || cy == NULL || flags == NULL) die("%s%ld%s", "out of memory", 0, "");

    if (strcmp(mode, "columns") == 0) {
        GwColumnsIn in = {c.v[0], c.v[1], c.v[2], c.v[3], c.v[4]};
        GwColumnsOut out = {cx, cy, flags};
        check(est_columns(&e, &in, &out, n), "estimate", "");
    } else {
        GwTelemetry *rows = malloc(n * sizeof *rows);
        GwRate *rates = malloc(n * sizeof *rates);
        if (rows == NULL || rates == NULL) die("%s%ld%s", "out of memory", 0, "");
        for (size_t r = 0; r < n; r++)
            rows[r] = (GwTelemetry){c.v[0][r], c.v[1][r], c.v[2][r], c.v[3][r], c.v[4][r]};
        if (strcmp(mode, "rows") == 0) {
            check(est_rows(&e, rows, rates, n), "estimate", "");
        } else {
            for (size_t r = 0; r < n; r++) check(est_one(&e, &rows[r], &rates[r]), "estimate", "");
        }
        for (size_t r = 0; r < n; r++) {
            cx[r] = rates[r].omega_cx;
            cy[r] = rates[r].omega_cy;
            flags[r] = rates[r].flags;
            if (rates[r].in_envelope != (rates[r].flags == 0)) die("%s%ld%s", "in_envelope disagrees with flags", 0, "");
        }
        free(rows);
        free(rates);
    }

    FILE *f = fopen(out_path, "w");
    if (f == NULL) die("%s: cannot write: %s%s", out_path, 0, strerror(errno));
    int ok = fprintf(f, "omega_cx,omega_cy,in_envelope,flags\n") > 0;
    size_t outside = 0;
    for (size_t r = 0; r < n && ok; r++) {
        ok = fprintf(f, "%.17g,%.17g,%s,%u\n", cx[r], cy[r], flags[r] ? "false" : "true", (unsigned)flags[r]) > 0;
        outside += flags[r] != 0;
    }
    if (fclose(f) != 0 || !ok) {
        remove(out_path);
        die("%s: write failed%s%s", out_path, 0, "");
    }
    fprintf(stderr, "estimate (C, %s, %s): %zu rows -> %s (%zu outside the envelope)\n",
            e.kind == GW_KIND_PAPER ? "paper-eq28" : "coupled-second-order", mode, n, out_path, outside);
    for (int k = 0; k < N_IN; k++) free(c.v[k]);
    free(cx);
    free(cy);
    free(flags);
    free(e.paper);
    free(e.coupled);
    return 0;
}
