/*
 * ibb-sim subcommands. Each command lives in its own host_sim/cmd_*.c file and is listed once in
 * the table in main.c. A command gets argv after its name and returns the process exit status
 * (0 ok, 1 ran with problems, 2 unusable input or bad usage).
 */
#ifndef IBB_SIM_COMMANDS_H
#define IBB_SIM_COMMANDS_H

typedef struct sim_command {
    const char *name;
    const char *usage;   /* one line: "replay LOG --out DIR [...]" */
    const char *summary; /* one line */
    int (*run)(int argc, char **argv);
} sim_command_t;

int cmd_replay(int argc, char **argv);
int cmd_wavelet(int argc, char **argv);
int cmd_calibrate(int argc, char **argv);
int cmd_console(int argc, char **argv);
int cmd_nmea(int argc, char **argv);

#endif
