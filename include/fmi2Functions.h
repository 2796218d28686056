/* FMI 2.0 co-simulation entry points, written for Spool from the FMI 2.0.4
 * standard (section 2.1.1). Spool FMUs export these names unprefixed. */
#ifndef SPOOL_FMI2_FUNCTIONS_H
#define SPOOL_FMI2_FUNCTIONS_H

#include "fmi2TypesPlatform.h"
#include "fmi2FunctionTypes.h"

#define fmi2Version "2.0"

#endif
