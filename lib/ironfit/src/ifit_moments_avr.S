/*
 * AVR fast path of the per-sample moment update (ifit_mom_add).
 *
 * void ifit_mom_accumulate(ifit_moments *m, int16_t x, int16_t y, int16_t z)
 * (ifit_moments_int.h): n += 1 and the sample's 34 monomials (degree 1..4)
 * added to m->s1, s2, s3, s4; ifit_mom_add does the checks. Same result,
 * bit for bit, as the portable C in ifit_moments.c (test/avr_moments runs
 * both in simavr and compares them); it exists because avr-gcc turns 64- and
 * 96-bit arithmetic into library calls that cost about 15,000 cycles a
 * sample, two and a half times this routine (about 5,900).
 *
 * Method: sign-magnitude. |x|,|y|,|z| (16 bit) and the six degree-2
 * magnitudes |q| (<= 2^30) are kept in a stack frame with their signs, all
 * as 4-byte magnitudes; every monomial of degree 2 to 4 is one 4 x 4 byte
 * product of two of them by the hardware 8x8 multiplier (product scanning
 * into P0..P7), then added to or subtracted from its little-endian two's
 * complement accumulator. One product routine and one accumulate serve
 * every degree (the zero high bytes of the smaller factors cost about 1,400
 * cycles a sample, and save 340 bytes of flash against a routine per
 * degree). The accumulators are walked in
 * struct order with Z, so the layout of ifit_moments (n at 0, s1[3] int32 at
 * 4, s2[6] int64 at 16, s3[10] int64 at 64, s4[15] 96-bit at 144) is part of
 * this contract; ifit_moments.c checks the offsets at compile time.
 */
#if defined(__AVR__) && !defined(IFIT_MOM_PORTABLE)
#include <avr/io.h>

#define P0 r2
#define P1 r3
#define P2 r4
#define P3 r5
#define P4 r6
#define P5 r7
#define P6 r8
#define P7 r9
#define ZERO r10
#define SG r11          /* 0: add the product, else subtract it */
#define SA r12          /* sign of the first factor, kept across calls */
#define OFFA r16        /* frame offsets of the two factors */
#define OFFB r17
#define A0 r18
#define A1 r19
#define A2 r20
#define A3 r21
#define B0 r22
#define B1 r23
#define B2 r24
#define B3 r25

/* Frame (Y-relative; the first byte is Y+1). Records are sign byte (0/1)
 * then the magnitude, 4 bytes little-endian (a coordinate's top two are 0),
 * so every monomial is one 4 x 4 byte product of two records. */
#define FR_X 1
#define FR_Y 6
#define FR_Z 11
#define FR_Q0 16        /* xx, xy, xz, yy, yz, zz */
#define FR_Q1 21
#define FR_Q2 26
#define FR_Q3 31
#define FR_Q4 36
#define FR_Q5 41
#define FRAME 45
#define QAT r14         /* frame offset of the next q record (degree 2) */


/* s1 accumulator at Z (int32) += sign-extended int16 lo:hi; Z += 4 */
.macro ACC_S16 lo, hi
  mov OFFA, \hi
  lsl OFFA
  sbc OFFA, OFFA
  ld r0, Z
  add r0, \lo
  st Z+, r0
  ld r0, Z
  adc r0, \hi
  st Z+, r0
  ld r0, Z
  adc r0, OFFA
  st Z+, r0
  ld r0, Z
  adc r0, OFFA
  st Z+, r0
.endm

/* A term: |record at OFFA| * |record at OFFB| with the signs' xor, added to
 * the accumulator at Z (Z moves past it). The B forms keep the first
 * factor of the previous term (still in A0..A3, SA). */
.macro QTERM oi, oj      /* degree 2: int64, and the product becomes the next q record */
  ldi OFFA, \oi
  ldi OFFB, \oj
  rcall qterm
.endm

.macro MOM3 oq, ov      /* degree 3: int64 */
  ldi OFFA, \oq
  ldi OFFB, \ov
  rcall term8
.endm

.macro MOM3B ov
  ldi OFFB, \ov
  rcall term8b
.endm

.macro MOM4 oa, ob      /* degree 4: 96 bits */
  ldi OFFA, \oa
  ldi OFFB, \ob
  rcall term12
.endm

.macro MOM4SQ oa
  ldi OFFA, \oa
  rcall term12sq
.endm

.macro MOM4B ob
  ldi OFFB, \ob
  rcall term12b
.endm

/* one partial product a*b into the 3-byte window (w0, w1, w2) */
.macro PART a, b, w0, w1, w2
  mul \a, \b
  add \w0, r0
  adc \w1, r1
  adc \w2, ZERO
.endm

  /* plain .text: out of the window next to libm (IFIT_NEAR_FP, ifit_pgm.h) */
  .section .text,"ax",@progbits
  .global ifit_mom_accumulate
  .type ifit_mom_accumulate, @function
ifit_mom_accumulate:
  /* libgcc's shared prologue (as -mcall-prologues uses it): saves r2..r17,
     r28, r29, makes a FRAME-byte frame at Y+1 and comes back at 1: */
  ldi r26, lo8(FRAME)
  ldi r27, hi8(FRAME)
  ldi r30, lo8(gs(1f))
  ldi r31, hi8(gs(1f))
  jmp __prologue_saves__
1:
  clr ZERO

  /* n += 1 (16 bit), then degree 1 from the signed arguments
     (x r23:r22, y r21:r20, z r19:r18) */
  movw r30, r24
  ld r26, Z
  ldd r27, Z+1
  adiw r26, 1
  st Z, r26
  std Z+1, r27
  adiw r30, 4
  movw r24, r22
  ldi OFFB, FR_X
  rcall take16
  movw r24, r20
  ldi OFFB, FR_Y
  rcall take16
  movw r24, r18
  ldi OFFB, FR_Z
  rcall take16

  /* degree 2: xx xy xz yy yz zz, stored for the higher degrees */
  ldi OFFA, FR_Q0
  mov QAT, OFFA
  QTERM FR_X, FR_X
  QTERM FR_X, FR_Y
  QTERM FR_X, FR_Z
  QTERM FR_Y, FR_Y
  QTERM FR_Y, FR_Z
  QTERM FR_Z, FR_Z

  /* degree 3: xxx xxy xxz xyy xyz xzz yyy yyz yzz zzz */
  MOM3 FR_Q0, FR_X
  MOM3B FR_Y
  MOM3B FR_Z
  MOM3 FR_Q1, FR_Y
  MOM3B FR_Z
  MOM3 FR_Q2, FR_Z
  MOM3 FR_Q3, FR_Y
  MOM3B FR_Z
  MOM3 FR_Q4, FR_Z
  MOM3 FR_Q5, FR_Z

  /* degree 4, canonical order xxxx .. zzzz as products of degree-2 terms */
  MOM4SQ FR_Q0
  MOM4B FR_Q1
  MOM4B FR_Q2
  MOM4B FR_Q3
  MOM4B FR_Q4
  MOM4B FR_Q5
  MOM4 FR_Q1, FR_Q3
  MOM4B FR_Q4
  MOM4B FR_Q5
  MOM4 FR_Q2, FR_Q5
  MOM4SQ FR_Q3
  MOM4B FR_Q4
  MOM4B FR_Q5
  MOM4 FR_Q4, FR_Q5
  MOM4SQ FR_Q5

  /* the shared epilogue: frees the frame, restores r2..r17, r28, r29, returns */
  clr r1
  adiw r28, FRAME
  ldi r30, 18
  jmp __epilogue_restores__
  .size ifit_mom_accumulate, .-ifit_mom_accumulate

/* X = Y + \off (frame address of a record) */
.macro FRAME_PTR off
  movw r26, r28
  add r26, \off
  adc r27, ZERO
.endm

/* degree 1: the coordinate in r25:r24 into the int32 accumulator at Z
 * (Z += 4), then its record (sign, |v|) at frame offset OFFB */
take16:
  ACC_S16 r24, r25
  FRAME_PTR OFFB
  clr OFFA
  tst r25
  brpl 1f
  com r25
  neg r24
  sbci r25, 0xFF
  inc OFFA
1:
  st X+, OFFA
  st X+, r24
  st X+, r25
  st X+, ZERO
  st X, ZERO
  ret

/* The terms' entry points: the product, then the accumulate with the
 * accumulator's width in r26 */
qterm:
  rcall mula
  FRAME_PTR QAT          /* the q record: sign and the low 4 bytes (the rest is 0) */
  st X+, SG
  st X+, P0
  st X+, P1
  st X+, P2
  st X, P3
  ldi r26, 5
  add QAT, r26
  rjmp acc8
term12sq:
  mov OFFB, OFFA         /* a square: the signs' xor is 0 */
term12:
  rcall mula
  rjmp acc12
term12b:
  rcall mulb
acc12:
  ldi r26, 12
  rjmp acc
term8b:
  rcall mulb
  rjmp acc8
term8:
  rcall mula
acc8:
  ldi r26, 8
/* Z[0..r26) += P0..P7 (SG == 0) or -= (SG != 0), Z += r26 (8 or 12).
 * A subtraction adds the ones' complement with a carry in: the low bytes
 * then get acc - P, and a carry out means no borrow. So both signs share one
 * add chain, and the high bytes are touched only when the carry says so (a
 * carry when adding, no carry when subtracting), which is rare: most
 * samples skip them; then they get the product's sign extension (0 or
 * 0xFF in FILL) and the carry. COM sets the carry, so it is the carry in. */
#define FILL r13
acc:
  add r26, r30           /* X: the end of the accumulator */
  mov r27, r31
  adc r27, ZERO
  mov FILL, SG
  neg FILL
  clc
  tst SG
  breq 1f
  .irp i, 2, 3, 4, 5, 6, 7, 8, 9       /* P0..P7 are r2..r9 */
  com r\i
  .endr
1:
  .irp i, 2, 3, 4, 5, 6, 7, 8, 9
  ld r0, Z
  adc r0, r\i
  st Z+, r0
  .endr
  brcs 2f                /* TST and branches keep the carry */
  tst SG
  brne 3f                /* no carry: a borrow if subtracting */
4:
  movw r30, r26
  ret
2:
  tst SG
  brne 4b                /* carry: a carry if adding */
3:                       /* CPSE keeps it too; Z and X are less than 256 apart */
  cpse r30, r26
  rjmp 5f
  ret
5:
  ld r0, Z
  adc r0, FILL
  st Z+, r0
  rjmp 3b

/* |record at OFFA| * |record at OFFB| (4 x 4 bytes) into P0..P7, the signs'
 * xor into SG; mulb keeps A0..A3 and SA from the last call */
mula:
  FRAME_PTR OFFA
  ld SA, X+
  ld A0, X+
  ld A1, X+
  ld A2, X+
  ld A3, X
mulb:
  FRAME_PTR OFFB
  ld SG, X+
  eor SG, SA
  ld B0, X+
  ld B1, X+
  ld B2, X+
  ld B3, X
  mul A0, B0
  movw P0, r0
  clr P2
  clr P3
  clr P4
  clr P5
  clr P6
  clr P7
  PART A0, B1, P1, P2, P3
  PART A1, B0, P1, P2, P3
  PART A0, B2, P2, P3, P4
  PART A1, B1, P2, P3, P4
  PART A2, B0, P2, P3, P4
  PART A0, B3, P3, P4, P5
  PART A1, B2, P3, P4, P5
  PART A2, B1, P3, P4, P5
  PART A3, B0, P3, P4, P5
  PART A1, B3, P4, P5, P6
  PART A2, B2, P4, P5, P6
  PART A3, B1, P4, P5, P6
  PART A2, B3, P5, P6, P7
  PART A3, B2, P5, P6, P7
  mul A3, B3
  add P6, r0
  adc P7, r1
  ret

#endif /* __AVR__ && !IFIT_MOM_PORTABLE */
