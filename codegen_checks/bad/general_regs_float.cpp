// Deliberately bad object: a double multiply, which -mgeneral-regs-only must refuse to compile.
double scale(int raw) { return raw * 1.5; }
