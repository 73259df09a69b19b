/*
 * Writes modelDescription.xml (to stdout) from the model's tables (fmu_model.h): the variable
 * table of biped7_fmu_vars.h as the FMU itself uses it, with the start values read from an
 * instance's data after fmu_model_start_values, i.e. exactly what fmi2Instantiate and fmi2Reset
 * set. Run at build time by build_fmu.py (linked with the FMU's own sources), never shipped.
 *
 *     gen_model_description SOURCE.c ...     the .c files listed in <SourceFiles>
 *
 * Also checks the table (unique names, known units and enumeration types, start values where
 * FMI needs them) and exits with status 1 on a problem.
 */
#include "fmu_model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void xml_text(FILE *f, const char *s)
{
    for (; s && *s; s++) {
        switch (*s) {
        case '&': fputs("&amp;", f); break;
        case '<': fputs("&lt;", f); break;
        case '>': fputs("&gt;", f); break;
        case '"': fputs("&quot;", f); break;
        case '\'': fputs("&apos;", f); break;
        default: fputc(*s, f);
        }
    }
}

static void attr(FILE *f, const char *name, const char *value)
{
    fprintf(f, " %s=\"", name);
    xml_text(f, value);
    fputc('"', f);
}

/* the shortest decimal that reads back as the same double */
static void real_str(char *buf, size_t n, double v)
{
    int prec = 1;
    /* no exponent for numbers whose integer digits fit */
    if (isfinite(v) && fabs(v) >= 1 && fabs(v) < 1e17) prec = (int)floor(log10(fabs(v))) + 1;
    for (; prec <= 17; prec++) {
        snprintf(buf, n, "%.*g", prec, v);
        if (strtod(buf, NULL) == v) return;
    }
}

static void attr_real(FILE *f, const char *name, double v)
{
    char buf[40];
    real_str(buf, sizeof buf, v);
    fprintf(f, " %s=\"%s\"", name, buf);
}

static const char *causality_str(fmu_causality c)
{
    static const char *s[] = {"parameter", "input", "output", "local", "independent"};
    return s[c];
}

static const char *variability_str(fmu_variability v)
{
    static const char *s[] = {"constant", "fixed", "tunable", "discrete", "continuous"};
    return s[v];
}

static const char *initial_str(fmu_initial i)
{
    static const char *s[] = {NULL, "exact", "approx", "calculated"};
    return s[i];
}

static int has_start(const fmu_var *v)
{
    return v->initial == FMU_EXACT || v->initial == FMU_APPROX || v->causality == FMU_INPUT
        || v->causality == FMU_PARAMETER;
}

static int check(const fmu_tables *t)
{
    int i, j, bad = 0;
    for (i = 0; i < t->n_vars; i++) {
        const fmu_var *v = &t->vars[i];
        for (j = 0; j < i; j++)
            if (strcmp(v->name, t->vars[j].name) == 0) { fprintf(stderr, "duplicate name %s\n", v->name); bad = 1; }
        if (fmu_model_find(v->vr) != i) { fprintf(stderr, "%s: value reference %u not found back\n", v->name, v->vr); bad = 1; }
        if (v->unit) {
            for (j = 0; j < t->n_units; j++) if (strcmp(v->unit, t->units[j].name) == 0) break;
            if (j == t->n_units) { fprintf(stderr, "%s: unit %s not defined\n", v->name, v->unit); bad = 1; }
        }
        if (v->type == FMU_ENUMERATION ? !(v->enum_type >= 0 && v->enum_type < t->n_enums)
                                       : !(v->enum_type < t->n_enums && (v->enum_type < 0 || v->type == FMU_INTEGER))) {
            fprintf(stderr, "%s: enumeration type\n", v->name);
            bad = 1;
        }
        if (v->type != FMU_REAL && v->variability == FMU_CONTINUOUS) {
            fprintf(stderr, "%s: only Real variables can be continuous\n", v->name);
            bad = 1;
        }
        if (v->causality == FMU_OUTPUT && v->deps != FMU_DEP_STATE && v->deps != FMU_DEP_INPUTS && v->initial != FMU_EXACT) {
            fprintf(stderr, "%s: a computed output needs deps STATE or INPUTS\n", v->name);
            bad = 1;
        }
        if (v->causality == FMU_PARAMETER && v->deps != FMU_DEP_MODEL && v->deps != FMU_DEP_NUMERICS) {
            fprintf(stderr, "%s: a parameter needs deps MODEL or NUMERICS\n", v->name);
            bad = 1;
        }
    }
    return bad;
}

/* Is vars[i] a continuous state of Model Exchange? Of which derivative (-1: none)? */
static int is_state(const fmu_tables *t, int i)
{
    int k;
    for (k = 0; k < t->n_states; k++) if (t->states[k].state == i) return 1;
    return 0;
}

static int state_of_derivative(const fmu_tables *t, int i)
{
    int k;
    for (k = 0; k < t->n_states; k++) if (t->states[k].derivative == i) return t->states[k].state;
    return -1;
}

/* 1-based ScalarVariable indices of the knowns an unknown (vars[iu]) depends on. Outputs and
 * derivatives: the inputs (deps INPUTS) and the continuous states (a state itself: only itself);
 * initial unknowns: the inputs (deps INPUTS), the parameters of deps MODEL and the states' start
 * values. */
static void dependencies(FILE *f, const fmu_tables *t, int iu, int initial)
{
    const fmu_var *u = &t->vars[iu];
    int i, n = 0;
    fputs(" dependencies=\"", f);
    for (i = 0; i < t->n_vars; i++) {
        const fmu_var *v = &t->vars[i];
        int dep = 0;
        if (v->causality == FMU_INPUT) dep = u->deps == FMU_DEP_INPUTS;
        else if (initial && v->causality == FMU_PARAMETER) dep = v->deps == FMU_DEP_MODEL;
        else if (initial && v->causality == FMU_OUTPUT && v->initial == FMU_EXACT) dep = 1;   /* the states */
        else if (!initial && is_state(t, i)) dep = is_state(t, iu) ? i == iu : 1;
        if (dep) fprintf(f, "%s%d", n++ ? " " : "", i + 1);
    }
    fputc('"', f);
    if (n > 0) {
        fputs(" dependenciesKind=\"", f);
        for (i = 0; i < n; i++) fprintf(f, "%sdependent", i ? " " : "");
        fputc('"', f);
    }
}

static void source_files(FILE *f, int argc, char **argv)
{
    int i;
    if (argc <= 1) return;
    fputs("    <SourceFiles>\n", f);
    for (i = 1; i < argc; i++) { fputs("      <File", f); attr(f, "name", argv[i]); fputs("/>\n", f); }
    fputs("    </SourceFiles>\n", f);
}

int main(int argc, char **argv)
{
    const fmu_tables *t = fmu_model_tables();
    fmu_model_data *d = (fmu_model_data *)calloc(1, sizeof *d);
    FILE *f = stdout;
    int i, j;
    if (!d || check(t)) return 1;
    fmu_model_start_values(d);

    fputs("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n", f);
    fputs("<!-- Generated by gen_model_description.c from the variable table biped7_fmu_vars.h: do not edit. -->\n", f);
    fputs("<fmiModelDescription fmiVersion=\"2.0\"", f);
    attr(f, "modelName", MODEL_IDENTIFIER);
    attr(f, "guid", MODEL_GUID);
    attr(f, "description", MODEL_DESCRIPTION);
    attr(f, "version", MODEL_VERSION);
    attr(f, "generationTool", "biped7 fmu_src/build_fmu.py (gen_model_description.c)");
    fprintf(f, " variableNamingConvention=\"flat\" numberOfEventIndicators=\"%d\">\n", t->n_event_indicators);

    fputs("  <ModelExchange", f);
    attr(f, "modelIdentifier", MODEL_IDENTIFIER);
    fputs(" needsExecutionTool=\"false\" completedIntegratorStepNotNeeded=\"false\""
          " canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"false\""
          " canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" providesDirectionalDerivative=\"true\">\n", f);
    source_files(f, argc, argv);
    fputs("  </ModelExchange>\n", f);

    fputs("  <CoSimulation", f);
    attr(f, "modelIdentifier", MODEL_IDENTIFIER);
    fputs(" needsExecutionTool=\"false\" canHandleVariableCommunicationStepSize=\"true\""
          " canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\""
          " canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"false\""
          " canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" providesDirectionalDerivative=\"true\">\n", f);
    source_files(f, argc, argv);
    fputs("  </CoSimulation>\n", f);

    fputs("  <UnitDefinitions>\n", f);
    for (i = 0; i < t->n_units; i++) {
        const fmu_unit *u = &t->units[i];
        fputs("    <Unit", f);
        attr(f, "name", u->name);
        fputs("><BaseUnit", f);
        if (u->kg) fprintf(f, " kg=\"%d\"", u->kg);
        if (u->m) fprintf(f, " m=\"%d\"", u->m);
        if (u->s) fprintf(f, " s=\"%d\"", u->s);
        if (u->rad) fprintf(f, " rad=\"%d\"", u->rad);
        fputs("/></Unit>\n", f);
    }
    fputs("  </UnitDefinitions>\n", f);

    /* Enumeration types that an Enumeration variable uses (the value lists of named Integers are
     * not types: their names stand in the variables' descriptions) */
    for (i = 0, j = 0; i < t->n_vars; i++) j += t->vars[i].type == FMU_ENUMERATION;
    if (j) fputs("  <TypeDefinitions>\n", f);
    for (i = 0; i < t->n_enums; i++) {
        int used = 0, k;
        for (k = 0; k < t->n_vars; k++) used |= t->vars[k].type == FMU_ENUMERATION && t->vars[k].enum_type == i;
        if (!used) continue;
        fputs("    <SimpleType", f);
        attr(f, "name", t->enums[i].name);
        attr(f, "description", t->enums[i].description);
        fputs(">\n      <Enumeration>\n", f);
        for (j = 0; j < t->n_items; j++) {
            if (strcmp(t->items[j].type, t->enums[i].name) != 0) continue;
            fputs("        <Item", f);
            attr(f, "name", t->items[j].name);
            fprintf(f, " value=\"%d\"", t->items[j].value);
            attr(f, "description", t->items[j].description);
            fputs("/>\n", f);
        }
        fputs("      </Enumeration>\n    </SimpleType>\n", f);
    }
    if (j) fputs("  </TypeDefinitions>\n", f);

    fputs("  <LogCategories>\n", f);
    for (i = 0; i < t->n_log_categories; i++) {
        fputs("    <Category", f);
        attr(f, "name", t->log_categories[2 * i]);
        attr(f, "description", t->log_categories[2 * i + 1]);
        fputs("/>\n", f);
    }
    fputs("  </LogCategories>\n", f);

    fputs("  <DefaultExperiment startTime=\"0\"", f);
    attr_real(f, "stopTime", MODEL_DEFAULT_STOP_TIME);
    attr_real(f, "stepSize", MODEL_DEFAULT_STEP_SIZE);
#ifdef MODEL_DEFAULT_TOLERANCE
    attr_real(f, "tolerance", MODEL_DEFAULT_TOLERANCE(d));
#endif
    fputs("/>\n", f);

    fputs("  <ModelVariables>\n", f);
    for (i = 0; i < t->n_vars; i++) {
        const fmu_var *v = &t->vars[i];
        const void *where = (const char *)d + v->offset;
        fprintf(f, "    <!-- %d -->\n    <ScalarVariable", i + 1);
        attr(f, "name", v->name);
        fprintf(f, " valueReference=\"%u\"", v->vr);
        attr(f, "description", v->description);
        attr(f, "causality", causality_str(v->causality));
        attr(f, "variability", variability_str(v->variability));
        if (initial_str(v->initial) && v->causality != FMU_PARAMETER && v->causality != FMU_INPUT)
            attr(f, "initial", initial_str(v->initial));
        fputs(">\n      ", f);
        switch (v->type) {
        case FMU_REAL:
            fputs("<Real", f);
            if (v->unit) attr(f, "unit", v->unit);
            if (isfinite(v->min)) attr_real(f, "min", v->min);
            if (isfinite(v->max)) attr_real(f, "max", v->max);
            if (has_start(v)) attr_real(f, "start", *(const double *)where);
            if (state_of_derivative(t, i) >= 0) fprintf(f, " derivative=\"%d\"", state_of_derivative(t, i) + 1);
            break;
        case FMU_INTEGER:
            fputs("<Integer", f);
            if (isfinite(v->min)) fprintf(f, " min=\"%d\"", (int)v->min);
            if (isfinite(v->max)) fprintf(f, " max=\"%d\"", (int)v->max);
            if (has_start(v)) fprintf(f, " start=\"%d\"", *(const int *)where);
            break;
        case FMU_BOOLEAN:
            fputs("<Boolean", f);
            if (has_start(v)) fprintf(f, " start=\"%s\"", *(const int *)where ? "true" : "false");
            break;
        case FMU_ENUMERATION:
            fputs("<Enumeration", f);
            attr(f, "declaredType", t->enums[v->enum_type].name);
            if (has_start(v)) fprintf(f, " start=\"%d\"", *(const int *)where);
            break;
        }
        fputs("/>\n    </ScalarVariable>\n", f);
    }
    fputs("  </ModelVariables>\n", f);

    fputs("  <ModelStructure>\n    <Outputs>\n", f);
    for (i = 0; i < t->n_vars; i++) {
        if (t->vars[i].causality != FMU_OUTPUT) continue;
        fprintf(f, "      <Unknown index=\"%d\"", i + 1);
        dependencies(f, t, i, 0);
        fprintf(f, "/> <!-- %s -->\n", t->vars[i].name);
    }
    fputs("    </Outputs>\n    <Derivatives>\n", f);
    for (j = 0; j < t->n_states; j++) {
        const int k = t->states[j].derivative;
        fprintf(f, "      <Unknown index=\"%d\"", k + 1);
        dependencies(f, t, k, 0);
        fprintf(f, "/> <!-- der(%s) = %s -->\n", t->vars[t->states[j].state].name, t->vars[k].name);
    }
    fputs("    </Derivatives>\n    <InitialUnknowns>\n", f);
    for (i = 0; i < t->n_vars; i++) {
        const fmu_var *v = &t->vars[i];
        if (v->causality != FMU_OUTPUT || (v->initial != FMU_CALCULATED && v->initial != FMU_APPROX)) continue;
        fprintf(f, "      <Unknown index=\"%d\"", i + 1);
        dependencies(f, t, i, 1);
        fprintf(f, "/> <!-- %s -->\n", v->name);
    }
    fputs("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n", f);
    free(d);
    return ferror(f) ? 1 : 0;
}
