/* The table of one component for benchmarks/closed_loop.c: compiled once per component
 * next to that component's generated model_table.h, with COMPONENT_TABLE renamed by -D
 * (plant_table, actuator_table, controller_table) as the model's model_* functions are,
 * so the three components link into one program. The main finds slots by name here
 * and takes the start values of every variable from it, as the FMI wrapper does.
 */
#include "model_table.h"

const native_variable *COMPONENT_TABLE(size_t *n_variables, size_t *n_slots)
{
    *n_variables = NATIVE_N_VARIABLES;
    *n_slots = NATIVE_N_SLOTS;
    return NATIVE_VARIABLES;
}
