/*
 * fmi2_host: a small fixed-step FMI 2.0 co-simulation master, in C99 on libc and libdl.
 *
 * It runs connected Co-Simulation FMUs (already unpacked) with the schedule of
 * balsi.fmi.cosimulate, so that the two can be compared call for call:
 *
 *   at every communication point t_k = t0 + k h, k = 0..n:
 *     for each unit, in the order given on the command line (Gauss-Seidel):
 *       set its connected inputs from the current outputs of their sources,
 *       then re-read its connected outputs (a unit after its sources sees their
 *       outputs for the inputs already set at t_k);
 *     if k == n: stop;
 *     every unit does fmi2DoStep(t_k, h) (inputs held over the step);
 *     re-read every unit's connected outputs.
 *
 * Usage (all value references are numbers; the Python side reads them from the
 * model descriptions):
 *
 *   fmi2_host [--t0 T0] --stop T_END --step H [--verbose]
 *             --unit NAME DIR MODEL_IDENTIFIER GUID     (one or more; the order of the schedule)
 *             [--start UNIT KIND VR VALUE]...           (set before initialisation; KIND r, i or b)
 *             [--connect SRC_UNIT SRC_VR DST_UNIT DST_VR]...   (real output -> real input)
 *             [--output UNIT KIND VR LABEL]...          (printed at the end)
 *
 * DIR is the unpacked FMU (the library is DIR/binaries/linux64/MODEL_IDENTIFIER.so).
 * On success it prints one JSON line on stdout:
 *
 *   {"steps": N, "t_end": T, "loop_seconds": W, "loop_cpu_seconds": C,
 *    "terminated": null, "outputs": {"LABEL": VALUE, ...}}
 *
 * loop_seconds is the wall-clock time (CLOCK_MONOTONIC) of the stepping loop only,
 * loop_cpu_seconds its process CPU time. "terminated" is the unit that asked to end the
 * run (fmi2DoStep returned fmi2Discard with fmi2Terminated true); the outputs are then
 * read after that step. Every other failing FMI call (status fmi2Discard, fmi2Error or
 * fmi2Fatal) ends the program with a message on stderr and exit status 1; bad command
 * lines exit with status 2.
 */
#define _POSIX_C_SOURCE 200809L

#include <dlfcn.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

#define MAX_UNITS 16
#define PLATFORM "linux64"
#define FMI_VERSION "2.0"  /* what fmi2GetVersion must return */

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization_mode;
    fmi2ExitInitializationModeTYPE *exit_initialization_mode;
    fmi2TerminateTYPE *terminate;
    fmi2GetVersionTYPE *get_version;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetIntegerTYPE *get_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2DoStepTYPE *do_step;
    fmi2GetBooleanStatusTYPE *get_boolean_status;
} Api;

typedef struct {
    const char *name, *dir, *model_identifier, *guid;
    void *library;
    Api fmi;
    fmi2Component c;
    /* connected outputs of this unit (the sources of connections), their current values */
    size_t n_out;
    fmi2ValueReference *out_vr;
    fmi2Real *out_val;
    /* connected inputs: value reference and where the value comes from */
    size_t n_in;
    fmi2ValueReference *in_vr;
    fmi2Real *in_val;
    size_t *in_src_unit, *in_src_slot;
} Unit;

typedef struct {
    size_t unit;
    char kind;
    fmi2ValueReference vr;
    const char *text;  /* the value (--start) or the label (--output) */
} Item;

static Unit units[MAX_UNITS];
static size_t n_units;
static int verbose;

static void die(int code, const char *fmt, ...) {
    va_list ap;
    fputs("fmi2_host: ", stderr);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    exit(code);
}

static void *xcalloc(size_t n, size_t size) {
    void *p = calloc(n ? n : 1, size);
    if (p == NULL) die(1, "out of memory");
    return p;
}

static const char *status_name(fmi2Status s) {
    switch (s) {
    case fmi2OK: return "fmi2OK";
    case fmi2Warning: return "fmi2Warning";
    case fmi2Discard: return "fmi2Discard";
    case fmi2Error: return "fmi2Error";
    case fmi2Fatal: return "fmi2Fatal";
    case fmi2Pending: return "fmi2Pending";
    }
    return "unknown status";
}

/* fmi2OK and fmi2Warning go on (the FMU's logger already printed the warning); anything else ends the run. */
static void check(const Unit *u, fmi2Status s, const char *call) {
    if (s != fmi2OK && s != fmi2Warning) die(1, "unit %s: %s returned %s", u->name, call, status_name(s));
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    if (status == fmi2OK && !verbose) return;
    fprintf(stderr, "fmi2_host: [%s] %s (%s): ", status_name(status), instance ? instance : "?",
            category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message ? message : "", ap);
    va_end(ap);
    fputc('\n', stderr);
}

/* dlsym returns void*; converting it to a function pointer through memcpy is the portable C99 way. */
static void load_symbol(Unit *u, void *slot, const char *name) {
    void *sym = dlsym(u->library, name);
    if (sym == NULL) die(1, "unit %s: %s/binaries/" PLATFORM "/%s.so does not export %s", u->name, u->dir,
                         u->model_identifier, name);
    memcpy(slot, &sym, sizeof sym);
}

static void load(Unit *u) {
    size_t len = strlen(u->dir) + strlen(u->model_identifier) + sizeof "/binaries/" PLATFORM "/.so";
    char *path = xcalloc(len, 1);
    snprintf(path, len, "%s/binaries/" PLATFORM "/%s.so", u->dir, u->model_identifier);
    u->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (u->library == NULL) die(1, "unit %s: cannot load %s: %s", u->name, path, dlerror());
    free(path);
    load_symbol(u, &u->fmi.instantiate, "fmi2Instantiate");
    load_symbol(u, &u->fmi.free_instance, "fmi2FreeInstance");
    load_symbol(u, &u->fmi.setup_experiment, "fmi2SetupExperiment");
    load_symbol(u, &u->fmi.enter_initialization_mode, "fmi2EnterInitializationMode");
    load_symbol(u, &u->fmi.exit_initialization_mode, "fmi2ExitInitializationMode");
    load_symbol(u, &u->fmi.terminate, "fmi2Terminate");
    load_symbol(u, &u->fmi.get_version, "fmi2GetVersion");
    load_symbol(u, &u->fmi.set_real, "fmi2SetReal");
    load_symbol(u, &u->fmi.get_real, "fmi2GetReal");
    load_symbol(u, &u->fmi.set_integer, "fmi2SetInteger");
    load_symbol(u, &u->fmi.get_integer, "fmi2GetInteger");
    load_symbol(u, &u->fmi.set_boolean, "fmi2SetBoolean");
    load_symbol(u, &u->fmi.get_boolean, "fmi2GetBoolean");
    load_symbol(u, &u->fmi.do_step, "fmi2DoStep");
    load_symbol(u, &u->fmi.get_boolean_status, "fmi2GetBooleanStatus");
    if (strcmp(u->fmi.get_version(), FMI_VERSION) != 0)
        die(1, "unit %s: fmi2GetVersion returned \"%s\", expected \"%s\"", u->name, u->fmi.get_version(),
            FMI_VERSION);
}

/* file:// URI of DIR/resources; bytes outside the unreserved set and '/' are percent-encoded. */
static char *resource_uri(const char *dir) {
    static const char hex[] = "0123456789ABCDEF";
    const char *tail = "/resources";
    size_t n = strlen(dir), k = 0, i;
    char *uri = xcalloc(3 * n + strlen(tail) + sizeof "file://", 1);
    k += (size_t)sprintf(uri, "file://");
    for (i = 0; i < n; i++) {
        unsigned char ch = (unsigned char)dir[i];
        if ((ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || strchr("-._~/", ch)) {
            uri[k++] = (char)ch;
        } else {
            uri[k++] = '%';
            uri[k++] = hex[ch >> 4];
            uri[k++] = hex[ch & 15];
        }
    }
    strcpy(uri + k, tail);
    return uri;
}

/* -- command line ------------------------------------------------------------------- */

static double parse_double(const char *s, const char *what) {
    char *end;
    double x;
    errno = 0;
    x = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE) die(2, "%s: expected a number, got \"%s\"", what, s);
    return x;
}

static fmi2ValueReference parse_vr(const char *s) {
    char *end;
    unsigned long x;
    errno = 0;
    x = strtoul(s, &end, 10);
    if (end == s || *end != '\0' || s[0] == '-' || errno == ERANGE || x > 0xFFFFFFFFul)
        die(2, "expected a value reference (an unsigned integer), got \"%s\"", s);
    return (fmi2ValueReference)x;
}

static size_t unit_index(const char *name) {
    size_t i;
    for (i = 0; i < n_units; i++)
        if (strcmp(units[i].name, name) == 0) return i;
    die(2, "unknown unit \"%s\" (declare it with --unit before using it)", name);
    return 0;
}

static char parse_kind(const char *s) {
    if (strcmp(s, "r") != 0 && strcmp(s, "i") != 0 && strcmp(s, "b") != 0)
        die(2, "expected a variable kind r (Real), i (Integer) or b (Boolean), got \"%s\"", s);
    return s[0];
}

static void check_label(const char *s) {
    const char *p;
    if (*s == '\0') die(2, "an output label must not be empty");
    for (p = s; *p; p++)
        if (!((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') || *p == '_' ||
              *p == '.'))
            die(2, "output label \"%s\": use letters, digits, '_' and '.' only", s);
}

static size_t add_slot(fmi2ValueReference **vr, size_t *n, fmi2ValueReference v) {
    size_t i;
    for (i = 0; i < *n; i++)
        if ((*vr)[i] == v) return i;
    (*vr)[(*n)++] = v;
    return *n - 1;
}

/* -- output --------------------------------------------------------------------------- */

static void print_number(double x) {
    if (x != x) fputs("NaN", stdout);  /* Python's json reads NaN and Infinity */
    else if (x > 1.7976931348623157e308) fputs("Infinity", stdout);
    else if (x < -1.7976931348623157e308) fputs("-Infinity", stdout);
    else printf("%.17g", x);
}

static double seconds(clockid_t id) {
    struct timespec ts;
    if (clock_gettime(id, &ts) != 0) die(1, "clock_gettime failed: %s", strerror(errno));
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv) {
    double t0 = 0.0, t_end = 0.0, h = 0.0, span, wall0, cpu0, wall, cpu;
    int have_stop = 0, have_step = 0, a;
    long n_steps, k = 0;
    size_t i, j, n_starts = 0, n_conns = 0, n_outs = 0, max_items = (size_t)argc;
    Item *starts = xcalloc(max_items, sizeof(Item)), *outs = xcalloc(max_items, sizeof(Item));
    size_t (*conns)[4] = xcalloc(max_items, sizeof *conns);  /* src unit, src vr, dst unit, dst vr */
    fmi2CallbackFunctions callbacks;
    const Unit *terminated = NULL;

    for (a = 1; a < argc; a++) {
        const char *opt = argv[a];
#define NEED(n) if (a + (n) >= argc) die(2, "%s needs %d argument(s)", opt, (n))
        if (strcmp(opt, "--t0") == 0) {
            NEED(1);
            t0 = parse_double(argv[++a], "--t0");
        } else if (strcmp(opt, "--stop") == 0) {
            NEED(1);
            t_end = parse_double(argv[++a], "--stop");
            have_stop = 1;
        } else if (strcmp(opt, "--step") == 0) {
            NEED(1);
            h = parse_double(argv[++a], "--step");
            have_step = 1;
        } else if (strcmp(opt, "--verbose") == 0) {
            verbose = 1;
        } else if (strcmp(opt, "--unit") == 0) {
            Unit *u;
            NEED(4);
            if (n_units == MAX_UNITS) die(2, "at most %d units", MAX_UNITS);
            for (i = 0; i < n_units; i++)
                if (strcmp(units[i].name, argv[a + 1]) == 0) die(2, "unit \"%s\" given twice", argv[a + 1]);
            u = &units[n_units++];
            u->name = argv[a + 1];
            u->dir = argv[a + 2];
            u->model_identifier = argv[a + 3];
            u->guid = argv[a + 4];
            a += 4;
        } else if (strcmp(opt, "--start") == 0 || strcmp(opt, "--output") == 0) {
            Item *it;
            NEED(4);
            it = opt[2] == 's' ? &starts[n_starts++] : &outs[n_outs++];
            it->unit = unit_index(argv[a + 1]);
            it->kind = parse_kind(argv[a + 2]);
            it->vr = parse_vr(argv[a + 3]);
            it->text = argv[a + 4];
            if (opt[2] == 's') parse_double(it->text, "--start value");
            else check_label(it->text);
            a += 4;
        } else if (strcmp(opt, "--connect") == 0) {
            NEED(4);
            conns[n_conns][0] = unit_index(argv[a + 1]);
            conns[n_conns][1] = parse_vr(argv[a + 2]);
            conns[n_conns][2] = unit_index(argv[a + 3]);
            conns[n_conns][3] = parse_vr(argv[a + 4]);
            if (conns[n_conns][0] == conns[n_conns][2]) die(2, "--connect: a unit cannot feed itself");
            n_conns++;
            a += 4;
        } else {
            die(2, "unknown argument \"%s\"", opt);
        }
#undef NEED
    }
    if (n_units == 0) die(2, "give at least one --unit NAME DIR MODEL_IDENTIFIER GUID");
    if (!have_stop || !have_step) die(2, "--stop and --step are required");
    span = t_end - t0;
    if (!(h > 0.0) || !(span > 0.0) || span > 1e300) die(2, "need --step > 0 and a finite --t0 < --stop");
    n_steps = (long)(span / h + 0.5);
    {  /* the same rule as balsi.fmi.ssp.check_step_fits: a whole number of steps, to 1e-9 relative */
        double miss = (double)n_steps * h - span, scale = t_end < 0 ? -t_end : t_end;
        if (miss < 0) miss = -miss;
        if (n_steps < 1 || miss > 1e-9 * (scale > 1.0 ? scale : 1.0))
            die(2, "the step %.17g does not fit the horizon [%.17g, %.17g]", h, t0, t_end);
    }

    /* the wiring: per destination unit its inputs, per source unit its connected outputs */
    for (i = 0; i < n_units; i++) {
        units[i].out_vr = xcalloc(n_conns, sizeof(fmi2ValueReference));
        units[i].in_vr = xcalloc(n_conns, sizeof(fmi2ValueReference));
        units[i].in_src_unit = xcalloc(n_conns, sizeof(size_t));
        units[i].in_src_slot = xcalloc(n_conns, sizeof(size_t));
    }
    for (j = 0; j < n_conns; j++) {
        Unit *src = &units[conns[j][0]], *dst = &units[conns[j][2]];
        size_t m;
        for (m = 0; m < dst->n_in; m++)
            if (dst->in_vr[m] == conns[j][3])
                die(2, "input %s.%zu is connected twice", dst->name, (size_t)conns[j][3]);
        dst->in_vr[dst->n_in] = (fmi2ValueReference)conns[j][3];
        dst->in_src_unit[dst->n_in] = conns[j][0];
        dst->in_src_slot[dst->n_in] = add_slot(&src->out_vr, &src->n_out, (fmi2ValueReference)conns[j][1]);
        dst->n_in++;
    }
    for (i = 0; i < n_units; i++) {
        units[i].out_val = xcalloc(units[i].n_out, sizeof(fmi2Real));
        units[i].in_val = xcalloc(units[i].n_in, sizeof(fmi2Real));
    }

    /* instantiate, set the start values, initialise */
    callbacks.logger = logger;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;
    callbacks.stepFinished = NULL;
    callbacks.componentEnvironment = NULL;
    for (i = 0; i < n_units; i++) {
        Unit *u = &units[i];
        char *uri = resource_uri(u->dir);
        load(u);
        u->c = u->fmi.instantiate(u->name, fmi2CoSimulation, u->guid, uri, &callbacks, fmi2False,
                                  verbose ? fmi2True : fmi2False);
        free(uri);
        if (u->c == NULL) die(1, "unit %s: fmi2Instantiate returned NULL", u->name);
        check(u, u->fmi.setup_experiment(u->c, fmi2False, 0.0, t0, fmi2False, 0.0), "fmi2SetupExperiment");
        for (j = 0; j < n_starts; j++) {
            const Item *it = &starts[j];
            double x = parse_double(it->text, "--start value");
            if (it->unit != i) continue;
            if (it->kind == 'r') {
                fmi2Real v = x;
                check(u, u->fmi.set_real(u->c, &it->vr, 1, &v), "fmi2SetReal (start value)");
            } else if (it->kind == 'i') {
                fmi2Integer v;
                if (!(x >= -2147483648.0 && x <= 2147483647.0) || (double)(fmi2Integer)x != x)
                    die(2, "--start %s i %u: \"%s\" is not a 32-bit integer", u->name, it->vr, it->text);
                v = (fmi2Integer)x;
                check(u, u->fmi.set_integer(u->c, &it->vr, 1, &v), "fmi2SetInteger (start value)");
            } else {
                fmi2Boolean v = x != 0.0 ? fmi2True : fmi2False;
                check(u, u->fmi.set_boolean(u->c, &it->vr, 1, &v), "fmi2SetBoolean (start value)");
            }
        }
        check(u, u->fmi.enter_initialization_mode(u->c), "fmi2EnterInitializationMode");
        check(u, u->fmi.exit_initialization_mode(u->c), "fmi2ExitInitializationMode");
    }
    for (i = 0; i < n_units; i++)
        if (units[i].n_out) check(&units[i], units[i].fmi.get_real(units[i].c, units[i].out_vr, units[i].n_out,
                                                                   units[i].out_val), "fmi2GetReal");

    /* the stepping loop: the schedule of balsi.fmi.cosimulate (see the top of this file) */
    wall0 = seconds(CLOCK_MONOTONIC);
    cpu0 = seconds(CLOCK_PROCESS_CPUTIME_ID);
    for (k = 0;; k++) {
        double t = t0 + (double)k * h;  /* as numpy's start_time + step * arange(n + 1) */
        for (i = 0; i < n_units; i++) {
            Unit *u = &units[i];
            if (u->n_in) {
                for (j = 0; j < u->n_in; j++) u->in_val[j] = units[u->in_src_unit[j]].out_val[u->in_src_slot[j]];
                check(u, u->fmi.set_real(u->c, u->in_vr, u->n_in, u->in_val), "fmi2SetReal");
            }
            if (u->n_out) check(u, u->fmi.get_real(u->c, u->out_vr, u->n_out, u->out_val), "fmi2GetReal");
        }
        if (k == n_steps) break;
        for (i = 0; i < n_units; i++) {
            Unit *u = &units[i];
            fmi2Status s = u->fmi.do_step(u->c, t, h, fmi2True);
            if (s == fmi2Discard) {
                fmi2Boolean stop = fmi2False;
                check(u, u->fmi.get_boolean_status(u->c, fmi2Terminated, &stop), "fmi2GetBooleanStatus");
                if (!stop) die(1, "unit %s: fmi2DoStep(%.17g, %.17g) returned fmi2Discard", u->name, t, h);
                if (terminated == NULL) terminated = u;
            } else if (s != fmi2OK && s != fmi2Warning) {
                die(1, "unit %s: fmi2DoStep(%.17g, %.17g) returned %s", u->name, t, h, status_name(s));
            }
        }
        if (terminated != NULL) break;
        for (i = 0; i < n_units; i++) {
            Unit *u = &units[i];
            if (u->n_out) check(u, u->fmi.get_real(u->c, u->out_vr, u->n_out, u->out_val), "fmi2GetReal");
        }
    }
    wall = seconds(CLOCK_MONOTONIC) - wall0;
    cpu = seconds(CLOCK_PROCESS_CPUTIME_ID) - cpu0;

    printf("{\"steps\": %ld, \"t_end\": ", k);
    print_number(t0 + (double)k * h);
    printf(", \"loop_seconds\": %.9g, \"loop_cpu_seconds\": %.9g, \"terminated\": ", wall, cpu);
    if (terminated != NULL) printf("\"%s\"", terminated->name);
    else fputs("null", stdout);
    fputs(", \"outputs\": {", stdout);
    for (j = 0; j < n_outs; j++) {
        const Item *it = &outs[j];
        Unit *u = &units[it->unit];
        double x;
        if (it->kind == 'r') {
            fmi2Real v;
            check(u, u->fmi.get_real(u->c, &it->vr, 1, &v), "fmi2GetReal");
            x = v;
        } else if (it->kind == 'i') {
            fmi2Integer v;
            check(u, u->fmi.get_integer(u->c, &it->vr, 1, &v), "fmi2GetInteger");
            x = (double)v;
        } else {
            fmi2Boolean v;
            check(u, u->fmi.get_boolean(u->c, &it->vr, 1, &v), "fmi2GetBoolean");
            x = v ? 1.0 : 0.0;
        }
        printf("%s\"%s\": ", j ? ", " : "", it->text);
        print_number(x);
    }
    fputs("}}\n", stdout);
    fflush(stdout);

    for (i = 0; i < n_units; i++) {
        Unit *u = &units[i];
        fmi2Status s = u->fmi.terminate(u->c);
        if (u != terminated) check(u, s, "fmi2Terminate");  /* a unit that ended the run may refuse it */
        u->fmi.free_instance(u->c);
        dlclose(u->library);
        free(u->out_vr);
        free(u->out_val);
        free(u->in_vr);
        free(u->in_val);
        free(u->in_src_unit);
        free(u->in_src_slot);
    }
    free(starts);
    free(outs);
    free(conns);
    return 0;
}
