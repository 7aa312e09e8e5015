/*
 * Minimal non-Python FMI 2.0 co-simulation host (C), to check that VFSBearing.fmu runs outside
 * Python. Usage:
 *
 *   minimal_host UNZIPPED_FMU_DIR MODEL_IDENTIFIER VR_UX VR_FX VR_NRINGS [bad]
 *
 * VR_UX is the value reference of ux (ux, uy, vx, vy, W must be consecutive, as in
 * VFSBearing), VR_FX that of Fx, VR_NRINGS that of n_rings. Drives 2000 steps of 1 ms with
 * ux = 0.2 sin(pi t), W = 1 MN and prints "Fx_max <value>"; with "bad" it sets n_rings = 9 and
 * prints the status of fmi2ExitInitializationMode ("exit_status 3" = fmi2Error).
 *
 * Build: gcc -O2 -I FMI -o minimal_host minimal_host.c -ldl -lm (FMI: the FMI 2.0 headers,
 * fmpy/c-code)
 * Run:   PYTHONPATH=<venv>/lib/python3.11/site-packages LD_PRELOAD=<prefix>/lib/libpython3.11.so \
 *        ./minimal_host ...
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h" /* the standard's types (fmpy's copy of the FMI 2.0 headers) */

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String cat,
                   fmi2String msg, ...)
{
    (void)env;
    (void)cat;
    va_list ap;
    va_start(ap, msg);
    printf("log [%s] status %d: ", name ? name : "", (int)status);
    vprintf(msg, ap);
    printf("\n");
    va_end(ap);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) { printf("missing %s\n", #name); return 2; }

int main(int argc, char** argv)
{
    if (argc < 6) { fprintf(stderr, "usage: %s DIR ID VR_UX VR_FX VR_NRINGS [bad]\n", argv[0]); return 2; }
    const char* dir = argv[1];
    const char* id = argv[2];
    unsigned vr_ux = (unsigned)atoi(argv[3]), vr_fx = (unsigned)atoi(argv[4]);
    unsigned vr_nr = (unsigned)atoi(argv[5]);
    int bad = argc > 6 && strcmp(argv[6], "bad") == 0;
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    void* lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen failed: %s\n", dlerror()); return 2; }
    snprintf(uri, sizeof uri, "file://%s/resources", dir);

    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationMode) LOAD(fmi2ExitInitializationMode)
    LOAD(fmi2Terminate) LOAD(fmi2SetReal) LOAD(fmi2GetReal)
    LOAD(fmi2SetInteger) LOAD(fmi2DoStep) LOAD(fmi2FreeInstance)

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", 1, "", uri, &cb, 0, 0);
    if (!c) { printf("instantiate failed\n"); return 2; }
    fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
    fmi2EnterInitializationMode(c);
    fmi2ValueReference in[5] = {vr_ux, vr_ux + 1, vr_ux + 2, vr_ux + 3, vr_ux + 4};
    double u[5] = {0.0, 0.0, 0.0, 0.0, 1.0e6};
    fmi2SetReal(c, &in[4], 1, &u[4]);
    if (bad) {
        int nine = 9;
        fmi2SetInteger(c, &vr_nr, 1, &nine);
    }
    fmi2Status s = fmi2ExitInitializationMode(c);
    printf("exit_status %d\n", s);
    if (bad) { fmi2FreeInstance(c); return 0; }
    double fmax = 0.0, h = 1e-3;
    for (int k = 1; k <= 2000; k++) {
        double t = k * h;
        u[0] = 0.2 * sin(M_PI * t);
        u[2] = 0.2 * M_PI * cos(M_PI * t);
        if (fmi2SetReal(c, in, 5, u) > 1) { printf("setReal failed\n"); return 1; }
        if ((s = fmi2DoStep(c, t - h, h, 1)) > 1) { printf("doStep status %d\n", s); return 1; }
        double fx;
        fmi2GetReal(c, &vr_fx, 1, &fx);
        if (fabs(fx) > fmax) fmax = fabs(fx);
    }
    printf("Fx_max %.10g\n", fmax);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
