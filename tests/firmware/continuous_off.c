/* The core built without the continuous mode (-DCOV_WITH_CONTINUOUS=0, as
 * the SwarmBot node is: mk/node.mk) refuses it and the cell grid with their
 * named errors, and still configures the discrete mode.  Prints the three
 * return codes of cov_config_init: discrete, continuous, cell grid. */
#include <stdio.h>
#include <string.h>

#include "covctl/coverage.h"

static void base(cov_config_t *c)
{
    memset(c, 0, sizeof *c);
    c->n_env = 4;
    c->env[1].x = FX_ONE;
    c->env[2].x = FX_ONE;
    c->env[2].y = FX_ONE;
    c->env[3].y = FX_ONE;
    c->m = 1;
    c->mu[0].x = FX_ONE / 2;
    c->mu[0].y = FX_ONE / 2;
    c->sigma[0] = FX_ONE / 4;
    c->gamma = FX_ONE / 2;
    c->zeta = FX_ONE / 2;
    c->a_min = FX_ONE / 10;
    c->pitch = FX_ONE / 50;
    c->forget_shift = 12;
}

int main(void)
{
    static cov_config_t cfg;
    int discrete;
    int continuous;
    int grid;
    base(&cfg);
    discrete = cov_config_init(&cfg);
    base(&cfg);
    cfg.mode = COV_MODE_CONTINUOUS;
    continuous = cov_config_init(&cfg);
    base(&cfg);
    cfg.cell_grid = 7;
    grid = cov_config_init(&cfg);
    printf("%d %d %d\n", discrete, continuous, grid);
    return 0;
}
