/* A minimal FMI 2.0 host for memory checking (valgrind): drives one Spool
 * FMU through a full life cycle, the state functions and a set of bad calls.
 * Usage: host LIB.so GUID RESOURCE_URI [IN0 IN1 IN1_LATER OUT_VR OUT_MIN OUT_MAX]:
 * the Reals of value references 0 and 1 are set to IN0 and IN1 (IN1 becomes
 * IN1_LATER at 0.5 s), and Real OUT_VR must end within [OUT_MIN, OUT_MAX].
 * The defaults fit an engine: 188.5 rad/s speed setpoint, 3000 -> 5000 N.m
 * load, engine_speed (value reference 3) within 100..300 rad/s. Exit 0 when
 * every call returned what it should. */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static int errors_logged = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    va_list ap;
    va_start(ap, message);
    char buf[4096];
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    if (status == fmi2Error) errors_logged++;
    fprintf(stderr, "[%s %d %s] %s\n", name, status, category, buf);
}

#define LOAD(name) fmi2##name##TYPE *name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name); \
    if (!name) { fprintf(stderr, "missing fmi2" #name "\n"); return 2; }
#define EXPECT(cond) do { if (!(cond)) { fprintf(stderr, "FAILED line %d: %s\n", __LINE__, #cond); failures++; } } while (0)

int main(int argc, char **argv) {
    if (argc != 4 && argc != 10) {
        fprintf(stderr, "usage: host LIB.so GUID RESOURCE_URI [IN0 IN1 IN1_LATER OUT_VR OUT_MIN OUT_MAX]\n");
        return 2;
    }
    double in0 = 188.5, in1 = 3000.0, in1_later = 5000.0, out_min = 100.0, out_max = 300.0;
    fmi2ValueReference out_vr = 3;
    if (argc == 10) {
        in0 = atof(argv[4]); in1 = atof(argv[5]); in1_later = atof(argv[6]);
        out_vr = (fmi2ValueReference)atoi(argv[7]); out_min = atof(argv[8]); out_max = atof(argv[9]);
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
    LOAD(Instantiate) LOAD(FreeInstance) LOAD(SetupExperiment) LOAD(EnterInitializationMode)
    LOAD(ExitInitializationMode) LOAD(DoStep) LOAD(GetReal) LOAD(SetReal) LOAD(GetFMUstate)
    LOAD(SetFMUstate) LOAD(FreeFMUstate) LOAD(SerializedFMUstateSize) LOAD(SerializeFMUstate)
    LOAD(DeSerializeFMUstate) LOAD(Terminate) LOAD(Reset) LOAD(SetDebugLogging)
    int failures = 0;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

    EXPECT(Instantiate("bad", fmi2CoSimulation, "{not-the-guid}", argv[3], &cb, 0, 0) == NULL);
    EXPECT(Instantiate("bad", fmi2CoSimulation, argv[2], "http://elsewhere/x", &cb, 0, 0) == NULL);
    EXPECT(Instantiate("bad", fmi2CoSimulation, argv[2], argv[3], NULL, 0, 0) == NULL);

    for (int round = 0; round < 2; round++) {
        fmi2Component c = Instantiate("m", fmi2CoSimulation, argv[2], argv[3], &cb, 0, 1);
        EXPECT(c != NULL);
        if (!c) return 1;
        const fmi2String cats[] = {"logEvents"};
        EXPECT(SetDebugLogging(c, 1, 1, cats) == fmi2OK);
        EXPECT(DoStep(c, 0.0, 0.01, 1) == fmi2Error); /* before initialization */
        fmi2ValueReference vr[2] = {0, 1};
        fmi2Real in[2] = {in0, in1};
        fmi2Real nan_in[1] = {NAN};
        EXPECT(SetReal(c, vr, 1, nan_in) == fmi2Error);
        EXPECT(SetReal(c, vr, 2, in) == fmi2OK);
        EXPECT(SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == fmi2OK);
        EXPECT(EnterInitializationMode(c) == fmi2OK);
        EXPECT(ExitInitializationMode(c) == fmi2OK);
        double t = 0.0;
        fmi2FMUstate s = NULL;
        for (int i = 0; i < 200; i++) {
            if (i == 50) { in[1] = in1_later; EXPECT(SetReal(c, vr, 2, in) == fmi2OK); }
            if (i == 100) EXPECT(GetFMUstate(c, &s) == fmi2OK);
            EXPECT(DoStep(c, t, 0.01, 1) == fmi2OK);
            t += 0.01;
        }
        EXPECT(DoStep(c, t + 1.0, 0.01, 1) == fmi2Error); /* not the last point */
        fmi2Real out[1];
        EXPECT(GetReal(c, &out_vr, 1, out) == fmi2OK);
        EXPECT(out[0] > out_min && out[0] < out_max);
        size_t size = 0;
        EXPECT(SerializedFMUstateSize(c, s, &size) == fmi2OK);
        fmi2Byte *buf = malloc(size);
        EXPECT(SerializeFMUstate(c, s, buf, size) == fmi2OK);
        fmi2FMUstate s2 = NULL;
        EXPECT(DeSerializeFMUstate(c, buf, size, &s2) == fmi2OK);
        buf[size / 2] ^= 0x55;
        fmi2FMUstate s3 = NULL;
        EXPECT(DeSerializeFMUstate(c, buf, size, &s3) == fmi2Error);
        EXPECT(DeSerializeFMUstate(c, buf, size / 3, &s3) == fmi2Error);
        EXPECT(s3 == NULL);
        free(buf);
        EXPECT(SetFMUstate(c, s2) == fmi2OK);
        EXPECT(GetFMUstate(c, &s) == fmi2OK); /* overwrite in place */
        EXPECT(FreeFMUstate(c, &s) == fmi2OK);
        EXPECT(FreeFMUstate(c, &s2) == fmi2OK);
        EXPECT(s == NULL && s2 == NULL);
        EXPECT(Terminate(c) == fmi2OK);
        EXPECT(DoStep(c, t, 0.01, 1) == fmi2Error); /* after terminate */
        if (round == 0) EXPECT(Reset(c) == fmi2OK);
        FreeInstance(c);
    }
    EXPECT(errors_logged >= 8);
    dlclose(lib);
    if (failures) fprintf(stderr, "%d check(s) failed\n", failures);
    else fprintf(stderr, "host: all checks passed\n");
    return failures ? 1 : 0;
}
