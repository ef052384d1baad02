/* maglab_fw.h: the firmware's two entry points (the HAL's main() calls them). */
#ifndef MAGLAB_FW_H
#define MAGLAB_FW_H

/* Reset everything; the coil stays off (nothing is written to the actuator before the host's first frame). */
void maglab_fw_init(void);

/* Handle the bytes received, the host-silence timeout and the sampling tick; call it as often as possible. */
void maglab_fw_poll(void);

#endif /* MAGLAB_FW_H */
