/* The bare echo of bench/can_echo.py in C: binds a socket in the rig's unix_dgram channel
 * directory (svea_sim/unix_bus.py), answers every CAN FD frame with ID 0x101 at once with a
 * 24-byte frame 0x181 carrying the first four payload bytes back, to every other socket
 * there.  Ends on SIGTERM.  Build: cc -O2 -o can_echo can_echo.c */
#include <dirent.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

struct canfd_frame { uint32_t can_id; uint8_t len, flags, res0, res1; uint8_t data[64]; };

static volatile sig_atomic_t stop;
static void on_term(int s) { (void)s; stop = 1; }

int main(int argc, char **argv) {
    if (argc != 2) { fprintf(stderr, "usage: can_echo CHANNEL_DIR\n"); return 2; }
    signal(SIGTERM, on_term);
    struct sockaddr_un me = {.sun_family = AF_UNIX};
    snprintf(me.sun_path, sizeof me.sun_path, "%s/%d-c.sock", argv[1], (int)getpid());
    int s = socket(AF_UNIX, SOCK_DGRAM, 0);
    if (s < 0 || bind(s, (struct sockaddr *)&me, sizeof me) < 0) { perror("can_echo: bind"); return 1; }
    struct timeval tv = {.tv_sec = 0, .tv_usec = 50000};
    setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    struct sockaddr_un peers[16];
    int n_peers = 0;
    struct timespec last = {0, 0};
    struct canfd_frame in, out;
    memset(&out, 0, sizeof out);
    out.can_id = 0x181; out.len = 24; out.flags = 0x04 | 0x01;   /* FDF | BRS */
    const char *own = strrchr(me.sun_path, '/') + 1;
    while (!stop) {
        ssize_t got = recv(s, &in, sizeof in, 0);
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        if ((now.tv_sec - last.tv_sec) * 1000000000L + (now.tv_nsec - last.tv_nsec) > 200000000L) {
            n_peers = 0;       /* the peers: every other socket of the channel */
            DIR *d = opendir(argv[1]);
            struct dirent *e;
            while (d && (e = readdir(d)) && n_peers < 16) {
                size_t l = strlen(e->d_name);
                if (l > 5 && !strcmp(e->d_name + l - 5, ".sock") && strcmp(e->d_name, own)) {
                    peers[n_peers].sun_family = AF_UNIX;
                    snprintf(peers[n_peers].sun_path, sizeof peers[n_peers].sun_path, "%s/%s", argv[1], e->d_name);
                    n_peers++;
                }
            }
            if (d) closedir(d);
            last = now;
        }
        if (got != (ssize_t)sizeof in || (in.can_id & 0x1FFFFFFF) != 0x101) continue;
        memcpy(out.data, in.data, 4);
        for (int i = 0; i < n_peers; i++)
            sendto(s, &out, sizeof out, MSG_DONTWAIT, (struct sockaddr *)&peers[i], sizeof peers[i]);
    }
    unlink(me.sun_path);
    return 0;
}
