/* Reads recorded states on stdin and prints the int8 network's action for each, one per
   line (tests/test_export_c.py compares with export.quantise.Int8Policy).
   Input, little-endian: uint32 maze count; per maze: MM_CELLS cell bytes (open sides
   N=1 E=2 S=4 W=8, goal 16), uint32 state count, then per state x, y, heading (bytes).
   The distances come from mm_flood, the plan from mm_plan, once per maze. */
#define MM_POLICY_IMPLEMENTATION
#include "policy.h"

#include <stdio.h>

static mm_maze_t maze;
static mm_plan_t plan;

static int read_u32(uint32_t *value)
{
    unsigned char b[4];
    if (fread(b, 1, 4, stdin) != 4) {
        return 0;
    }
    *value = (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
    return 1;
}

int main(void)
{
    uint32_t mazes, states, m, s;
    if (!mm_network_check()) {
        printf("crc mismatch\n");
        return 1;
    }
    if (!read_u32(&mazes)) {
        return 2;
    }
    for (m = 0; m < mazes; m++) {
        if (fread(maze.cell, 1, MM_CELLS, stdin) != MM_CELLS || !read_u32(&states)) {
            return 2;
        }
        mm_flood(&maze);
        mm_plan(&maze, &plan);
        for (s = 0; s < states; s++) {
            unsigned char state[3];
            if (fread(state, 1, 3, stdin) != 3) {
                return 2;
            }
            printf("%d\n", mm_act(&maze, &plan, state[0], state[1], state[2]));
        }
    }
    return 0;
}
