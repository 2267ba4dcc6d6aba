# Host programs: the simulator command line (simcli/), scenario files (scenario/), and later assistd.
