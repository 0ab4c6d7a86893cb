/*
 * eCall Minimum Set of Data (EN 15722, MSD format version 2) of an event record, ASN.1 UPER.
 *
 * ECallMessage ::= SEQUENCE { id INTEGER (0..255) -- 2 --, msd OCTET STRING (MSDMessage, UPER) }
 * MSDMessage   ::= SEQUENCE { msdStructure, optionalAdditionalData OPTIONAL (absent), ... }
 * MSDStructure ::= SEQUENCE { messageIdentifier (0..255), control { automaticActivation,
 *     testCall, positionCanBeTrusted, vehicleType ENUMERATED (1..13, ...) }, VIN (17 characters
 *     of "0-9A-HJ-NPR-Z", 6 bits each), vehiclePropulsionStorageType (7 BOOLEAN DEFAULT FALSE, ...),
 *     timestamp (0..2^32-1, UTC seconds), vehicleLocation { latitude, longitude: int32
 *     milliarcseconds, 0x7FFFFFFF when invalid }, vehicleDirection (0..255: 2 deg steps, 255
 *     unknown), recentVehicleLocationN1/N2 OPTIONAL { latitudeDelta, longitudeDelta: -512..511 in
 *     100 milliarcseconds }, numberOfPassengers (0..255) OPTIONAL, ... }
 * The Python decoder tools/ibb/msd.py reads it back (round trip in tools/tests/test_msd.py).
 */
#ifndef IBB_MSD_H
#define IBB_MSD_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "record/record.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MSD_MAX_BYTES 140u

typedef struct msd_vehicle {
    char vin[18];               /* 17 characters + NUL; invalid characters are an error */
    uint8_t vehicle_type;       /* 1 = passenger vehicle class M1 ... 13 */
    uint8_t propulsion;         /* bit0 gasoline, 1 diesel, 2 CNG, 3 LPG, 4 electric, 5 hydrogen, 6 other */
    bool test_call;
    int passengers;             /* < 0: not sent */
} msd_vehicle_t;

typedef struct msd_fields {
    uint8_t message_id;
    bool automatic, test_call, position_trusted;
    uint8_t vehicle_type;
    char vin[18];
    uint8_t propulsion;
    uint32_t timestamp;
    int32_t lat_mas, lon_mas;
    uint8_t direction;
    bool have_n1, have_n2;
    int16_t n1_dlat, n1_dlon, n2_dlat, n2_dlon;
    int passengers;
} msd_fields_t;

/* Fields of an MSD from a record (automatic activation; position trusted when the navigator had a
 * position and 2.45 sigma_h <= 150 m, i.e. 95 % within 150 m; recent positions from the 2 Hz
 * pre-crash ring 1 s and 2 s before time zero). */
int msd_from_record(const ibb_record_t *r, const msd_vehicle_t *v, uint8_t message_id, msd_fields_t *f);
/* UPER encoding into out (cap >= MSD_MAX_BYTES). Returns the length or IBB_EINVAL / IBB_ENOSPC. */
int msd_encode(const msd_fields_t *f, uint8_t *out, size_t cap);

#ifdef __cplusplus
}
#endif
#endif
