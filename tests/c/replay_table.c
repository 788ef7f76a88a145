/* Replays the lookup table of a generated header from the maze's start and prints the
   actions, then "goal", "stuck" or "timeout" (after 1024 actions, planner.rl.evaluate's
   limit: the longest contest routes take 471); tests/test_export_c.py compares with Python. */
#define MM_POLICY_IMPLEMENTATION
#include "policy.h"

#include <stdio.h>

int main(void)
{
    int x = MM_START_X, y = MM_START_Y, heading = MM_START_HEADING, steps;
    if (!mm_table_check()) {
        printf("crc mismatch\n");
        return 1;
    }
    for (steps = 0; steps < 1024; steps++) {
        int action = mm_table[(heading * MM_HEIGHT + y) * MM_WIDTH + x];
        if (action == MM_GOAL) {
            printf("goal\n");
            return 0;
        }
        if (action == MM_NONE) {
            printf("stuck\n");
            return 0;
        }
        printf("%s ", mm_action_names[action]);
        mm_step(action, &x, &y, &heading);
    }
    printf("%s\n", mm_table[(heading * MM_HEIGHT + y) * MM_WIDTH + x] == MM_GOAL ? "goal" : "timeout");
    return 0;
}
