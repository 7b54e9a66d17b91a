/* Symbol table of an AVR ELF image (names, values, sizes). */
#ifndef PL_AVRSIM_ELF_SYMBOLS_H
#define PL_AVRSIM_ELF_SYMBOLS_H

#include <stddef.h>
#include <stdint.h>

/* AVR ELF puts data-space symbols at 0x800000 + address. */
#define ELFSYM_DATA_BASE 0x800000u

typedef struct elfsym {
    char *name;
    uint32_t value;
    uint32_t size;
} elfsym;

typedef struct elfsym_table {
    elfsym *items;
    size_t count;
} elfsym_table;

/* 0 on success (an image without a symbol table gives an empty table). */
int elfsym_load(elfsym_table *t, const char *path);
const elfsym *elfsym_find(const elfsym_table *t, const char *name);
void elfsym_free(elfsym_table *t);

#endif
