/*
 * Symbol table of the AVR image, read with libelf: the harness needs the addresses
 * of the heap start (stack painting), the main-loop function (loop timing) and the
 * Arduino core's Serial objects (ring-buffer drops). simavr's ELF loader keeps none
 * of these in the Debian build.
 */
#include "elf_symbols.h"

#include <fcntl.h>
#include <gelf.h>
#include <libelf.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

int elfsym_load(elfsym_table *t, const char *path)
{
    memset(t, 0, sizeof *t);
    if (elf_version(EV_CURRENT) == EV_NONE)
        return -1;
    int fd = open(path, O_RDONLY);
    if (fd < 0)
        return -1;
    Elf *e = elf_begin(fd, ELF_C_READ, NULL);
    if (!e) {
        close(fd);
        return -1;
    }
    Elf_Scn *scn = NULL;
    while ((scn = elf_nextscn(e, scn)) != NULL) {
        GElf_Shdr sh;
        if (!gelf_getshdr(scn, &sh) || sh.sh_type != SHT_SYMTAB)
            continue;
        Elf_Data *d = elf_getdata(scn, NULL);
        if (!d || sh.sh_entsize == 0)
            continue;
        size_t n = sh.sh_size / sh.sh_entsize;
        t->items = calloc(n ? n : 1, sizeof *t->items);
        if (!t->items)
            break;
        for (size_t i = 0; i < n; i++) {
            GElf_Sym s;
            if (!gelf_getsym(d, (int)i, &s))
                continue;
            const char *name = elf_strptr(e, sh.sh_link, s.st_name);
            if (!name || !*name)
                continue;
            elfsym *it = &t->items[t->count++];
            it->name = strdup(name);
            it->value = (uint32_t)s.st_value;
            it->size = (uint32_t)s.st_size;
        }
        break;
    }
    elf_end(e);
    close(fd);
    return 0;
}

const elfsym *elfsym_find(const elfsym_table *t, const char *name)
{
    for (size_t i = 0; i < t->count; i++)
        if (strcmp(t->items[i].name, name) == 0)
            return &t->items[i];
    return NULL;
}

void elfsym_free(elfsym_table *t)
{
    for (size_t i = 0; i < t->count; i++)
        free(t->items[i].name);
    free(t->items);
    memset(t, 0, sizeof *t);
}
