/* FMI 2.0 platform types, written for Spool from the FMI 2.0.4 standard
 * (section 2.1.2 "Platform Dependent Definitions"). The names are the
 * standard's; the layout is the standard's default for the "default" platform. */
#ifndef SPOOL_FMI2_TYPES_PLATFORM_H
#define SPOOL_FMI2_TYPES_PLATFORM_H

#define fmi2TypesPlatform "default"

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;

#define fmi2True 1
#define fmi2False 0

#endif
