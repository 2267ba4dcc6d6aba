# Checks on what the compiler generates for production targets.
