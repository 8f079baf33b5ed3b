/* The closed loop of plant, actuator and controller in plain C: the three native models
 * (fmus/csrc/<component>_model.c with their kernels) called directly, without FMI and without a
 * master: the yardstick of benchmarks/native.py.
 *
 * Each component's model, kernel and table (closed_loop_component.c) are compiled in
 * their own translation units against that component's generated model_table.h, with
 * model_new, model_start, model_step, model_free, native_repr and COMPONENT_TABLE
 * renamed by -D to plant_*, actuator_* and controller_*. What the run is made of comes
 * from the driver on stdin, one item a line, so the program does the work the master
 * does and nothing else:
 *
 *     param COMPONENT NAME VALUE        a parameter the master sets (the .ssv's)
 *     connect FROM OUTPUT TO INPUT      a connection of the .ssd
 *     init C1 C2 C3                     the order of leaving initialisation
 *     step C1 C2 C3                     the Gauss-Seidel stepping order
 *     times N t_0 ... t_N               the communication points (h_k = t_k+1 - t_k)
 *
 * As the master: every value starts at its start value, the parameters are set, the
 * connected inputs take their outputs' start values (the exchange in initialisation
 * mode); then each component in the init order takes its inputs from the outputs of
 * those before it and starts (model_start at t_0); each step, each component in the
 * step order takes its inputs from the newest outputs and steps from t_k over h_k.
 *
 *     ./closed_loop REPEAT < run.txt
 *
 * prints per repeat "run WALL_S CPU_S" of the whole run (create, start, every step,
 * free), then "final COMPONENT NAME VALUE" (%.17g) for every output at the last time.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "model.h"

#define DECLARE(p)                                                                      \
    native_core *p##_model_new(void);                                                   \
    int p##_model_start(native_core *core, double *values, double t0, char *message);   \
    int p##_model_step(native_core *core, double *values, double t, double h,           \
                       char *message);                                                  \
    void p##_model_free(native_core *core);                                             \
    const native_variable *p##_table(size_t *n_variables, size_t *n_slots);
DECLARE(plant)
DECLARE(actuator)
DECLARE(controller)

#define N_COMPONENTS 3
#define MAX_LINKS 256

typedef struct {
    const char *name;
    native_core *(*create)(void);
    int (*start)(native_core *, double *, double, char *);
    int (*step)(native_core *, double *, double, double, char *);
    void (*destroy)(native_core *);
    const native_variable *(*variables)(size_t *, size_t *);
    const native_variable *table;
    size_t n_variables, n_slots;
    double *initial;       /* start values with the parameters set */
    double *values;        /* the values of the run */
    native_core *core;
    size_t n_links;        /* connections into this component */
    size_t link_from[MAX_LINKS], link_slot[MAX_LINKS], link_source[MAX_LINKS];
} component;

#define COMPONENT(p)                                                                    \
    {.name = #p, .create = p##_model_new, .start = p##_model_start, .step = p##_model_step, \
     .destroy = p##_model_free, .variables = p##_table}
static component COMPONENTS[N_COMPONENTS] = {
    COMPONENT(plant), COMPONENT(actuator), COMPONENT(controller)};

static void fail(const char *what, const char *name)
{
    fprintf(stderr, "closed_loop: %s %s\n", what, name);
    exit(2);
}

static size_t component_index(const char *name)
{
    for (size_t i = 0; i < N_COMPONENTS; i++)
        if (strcmp(COMPONENTS[i].name, name) == 0)
            return i;
    fail("no component", name);
    return 0;
}

static size_t slot_of(const component *c, const char *name)
{
    for (size_t i = 0; i < c->n_variables; i++)
        if (strcmp(c->table[i].name, name) == 0)
            return c->table[i].slot;
    fail(c->name, name);
    return 0;
}

/* The inputs of ``c`` from the current outputs they are connected to. */
static void take_inputs(component *c)
{
    for (size_t k = 0; k < c->n_links; k++)
        c->values[c->link_slot[k]] = COMPONENTS[c->link_from[k]].values[c->link_source[k]];
}

static void check(int result, const component *c, const char *call, const char *message)
{
    if (result > 0) {
        fprintf(stderr, "closed_loop: %s: %s: %s\n", c->name, call, message);
        exit(1);
    }
}

static double seconds(clockid_t clock)
{
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv)
{
    const int repeat = argc == 2 ? atoi(argv[1]) : 0;
    if (repeat < 1) {
        fprintf(stderr, "usage: %s REPEAT < run.txt\n", argv[0]);
        return 2;
    }
    for (size_t i = 0; i < N_COMPONENTS; i++) {
        component *c = &COMPONENTS[i];
        c->table = c->variables(&c->n_variables, &c->n_slots);
        c->initial = calloc(c->n_slots, sizeof(double));
        c->values = calloc(c->n_slots, sizeof(double));
        for (size_t k = 0; k < c->n_variables; k++)
            for (size_t j = 0; j < c->table[k].count; j++)
                c->initial[c->table[k].slot + j] = c->table[k].start;
    }
    size_t init_order[N_COMPONENTS], step_order[N_COMPONENTS], n_times = 0;
    double *times = NULL;
    char word[64], a[256], b[256], x[256], y[256];
    int have_init = 0, have_step = 0;
    while (scanf("%63s", word) == 1) {
        if (strcmp(word, "param") == 0) {
            double value;
            if (scanf("%255s %255s %lf", a, b, &value) != 3)
                fail("bad line", word);
            component *c = &COMPONENTS[component_index(a)];
            c->initial[slot_of(c, b)] = value;
        } else if (strcmp(word, "connect") == 0) {
            if (scanf("%255s %255s %255s %255s", a, b, x, y) != 4)
                fail("bad line", word);
            const size_t from = component_index(a);
            component *to = &COMPONENTS[component_index(x)];
            if (to->n_links == MAX_LINKS)
                fail("too many connections into", x);
            to->link_from[to->n_links] = from;
            to->link_source[to->n_links] = slot_of(&COMPONENTS[from], b);
            to->link_slot[to->n_links] = slot_of(to, y);
            to->n_links++;
        } else if (strcmp(word, "init") == 0 || strcmp(word, "step") == 0) {
            size_t *order = word[0] == 'i' ? init_order : step_order;
            for (size_t i = 0; i < N_COMPONENTS; i++) {
                if (scanf("%255s", a) != 1)
                    fail("bad line", word);
                order[i] = component_index(a);
            }
            *(word[0] == 'i' ? &have_init : &have_step) = 1;
        } else if (strcmp(word, "times") == 0) {
            if (scanf("%zu", &n_times) != 1 || n_times < 1)
                fail("bad line", word);
            times = malloc((n_times + 1) * sizeof(double));
            for (size_t k = 0; k <= n_times; k++)
                if (scanf("%lf", &times[k]) != 1)
                    fail("bad line", word);
        } else {
            fail("unknown item", word);
        }
    }
    if (times == NULL || !have_init || !have_step)
        fail("incomplete input:", "times, init and step are needed");

    char message[NATIVE_MESSAGE_SIZE] = "";
    for (int rep = 0; rep < repeat; rep++) {
        const double wall0 = seconds(CLOCK_MONOTONIC), cpu0 = seconds(CLOCK_PROCESS_CPUTIME_ID);
        for (size_t i = 0; i < N_COMPONENTS; i++) {
            component *c = &COMPONENTS[i];
            c->core = c->create();
            if (c->core == NULL)
                fail("out of memory in", c->name);
            memcpy(c->values, c->initial, c->n_slots * sizeof(double));
        }
        for (size_t i = 0; i < N_COMPONENTS; i++)      /* the exchange in initialisation */
            take_inputs(&COMPONENTS[i]);
        for (size_t i = 0; i < N_COMPONENTS; i++) {
            component *c = &COMPONENTS[init_order[i]];
            take_inputs(c);
            check(c->start(c->core, c->values, times[0], message), c, "model_start", message);
        }
        for (size_t k = 0; k < n_times; k++) {
            const double t = times[k], h = times[k + 1] - times[k];
            for (size_t i = 0; i < N_COMPONENTS; i++) {
                component *c = &COMPONENTS[step_order[i]];
                take_inputs(c);
                check(c->step(c->core, c->values, t, h, message), c, "model_step", message);
            }
        }
        for (size_t i = 0; i < N_COMPONENTS; i++)
            COMPONENTS[i].destroy(COMPONENTS[i].core);
        const double wall = seconds(CLOCK_MONOTONIC) - wall0;
        const double cpu = seconds(CLOCK_PROCESS_CPUTIME_ID) - cpu0;
        printf("run %.9f %.9f\n", wall, cpu);
    }
    for (size_t i = 0; i < N_COMPONENTS; i++) {
        const component *c = &COMPONENTS[i];
        for (size_t k = 0; k < c->n_variables; k++)
            if (c->table[k].causality == 'o')
                printf("final %s %s %.17g\n", c->name, c->table[k].name,
                       c->values[c->table[k].slot]);
    }
    return 0;
}
